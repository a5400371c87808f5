"""Learner checkpoint files (``learner_state`` JSON): written atomically, read with validation. No ROS.

Every checkpoint carries ``checkpoint``: {schema_version, robot, algorithm, params_hash}. :func:`load`
refuses a file that is not this learner's (another robot, another algorithm, an older schema, a file
without the stamp, torn JSON): it is moved aside to a new unique name (``<path>.unreadable``,
``<path>.refused``, then ``.1``, ``.2``, ...; an earlier copy is never overwritten) and the learner starts
fresh. A different parameters hash is only reported: the file is still this learner's.

:class:`Writer` saves without ever raising: a save that fails (read-only, missing or full folder) is
logged once, retried on the next save, and the learning stays in memory; the first success after a
failure is logged too.
"""
from __future__ import annotations

import dataclasses
import json
import os

from msgs_json import codec

SCHEMA_VERSION = 1


def params_hash(params) -> str:
    """A short, stable hash of a learner's parameters (a dataclass or a plain dict)."""
    return codec.stable_hash(dataclasses.asdict(params) if dataclasses.is_dataclass(params) else dict(params))


def stamped(state: dict, robot: int, algorithm: str, phash: str) -> dict:
    """``state`` with the checkpoint stamp that :func:`load` checks."""
    return {**state, "checkpoint": {"schema_version": SCHEMA_VERSION, "robot": int(robot), "algorithm": algorithm,
                                    "params_hash": phash}}


def save(path: str, state: dict) -> None:
    """Write ``state`` so that a crash mid-write never leaves a torn checkpoint (raises OSError)."""
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    tmp = f"{path}.tmp{os.getpid()}"
    try:
        with open(tmp, "w") as f:
            json.dump(state, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def keep_aside(path: str, tag: str) -> str:
    """Move ``path`` to ``<path>.<tag>``, or ``.<tag>.1``, ``.2``, ... whichever is free; returns the new name.

    A hard link claims the name atomically, so an earlier copy is never replaced."""
    for k in range(10_000):
        kept = f"{path}.{tag}" + (f".{k}" if k else "")
        try:
            os.link(path, kept)
        except FileExistsError:
            continue
        except OSError:  # no hard links here: claim the name by exclusive creation
            try:
                fd = os.open(kept, os.O_WRONLY | os.O_CREAT | os.O_EXCL)
            except FileExistsError:
                continue
            os.close(fd)
            os.replace(path, kept)
            return kept
        os.unlink(path)
        return kept
    raise OSError(f"no free name to keep {path} aside")


def load(path: str, robot: int | None = None, algorithm: str | None = None, phash: str | None = None,
         force_fresh: bool = False) -> tuple[dict | None, str | None]:
    """(state, note) for this learner's checkpoint at ``path``.

    - no file: (None, None);
    - ``force_fresh``: the file is kept aside as ``<path>.previous`` and (None, message);
    - unreadable, or not this learner's (``robot`` / ``algorithm`` given and different, no stamp, another
      schema version): kept aside and (None, message naming the reason and the new name);
    - this learner's: (state, None), or (state, warning) if the parameters hash differs.
    """
    if not path or not os.path.exists(path):
        return None, None
    if force_fresh:
        kept = keep_aside(path, "previous")
        return None, f"--force-fresh: starting over; the previous checkpoint {path} was kept as {kept}"
    try:
        with open(path, "rb") as f:
            state = codec.decode("learner_state", f.read(), topic=path)
    except (OSError, ValueError) as exc:
        kept = keep_aside(path, "unreadable")
        return None, f"checkpoint {path} unreadable ({exc}); kept as {kept}"
    why = _mismatch(state, robot, algorithm)
    if why:
        kept = keep_aside(path, "refused")
        return None, f"checkpoint {path} refused: {why}; kept as {kept}"
    stamp = state["checkpoint"]
    if phash is not None and stamp.get("params_hash") != phash:
        return state, (f"checkpoint {path} was written with other parameters (hash {stamp.get('params_hash')}, "
                       f"now {phash}); resuming its matrix with the current parameters")
    return state, None


def _mismatch(state: dict, robot: int | None, algorithm: str | None) -> str | None:
    stamp = state.get("checkpoint")
    if not isinstance(stamp, dict):
        return "it has no checkpoint stamp (robot, algorithm, schema version)"
    if stamp.get("schema_version") != SCHEMA_VERSION:
        return f"schema version {stamp.get('schema_version')!r}, this SocBots reads {SCHEMA_VERSION}"
    if robot is not None and (stamp.get("robot") != robot or state.get("robot") != robot):
        return f"it is robot {stamp.get('robot')}'s, this is robot {robot}"
    if algorithm is not None and stamp.get("algorithm") != algorithm:
        return f"it is a {stamp.get('algorithm')!r} learner's, this is {algorithm!r}"
    return None


class Writer:
    """Checkpoint saves that never raise. ``save(state)`` -> True if written."""

    def __init__(self, path: str, log):
        self.path, self.log = path, log  # log: a logger with error() and info()
        self.failures = 0
        self.written = 0
        self._failing = False

    def save(self, state: dict) -> bool:
        if not self.path:
            return False
        try:
            save(self.path, state)
        except (OSError, TypeError, ValueError) as exc:
            self.failures += 1
            if not self._failing:
                self._failing = True
                self.log.error(f"cannot write checkpoint {self.path} ({exc}); the learning stays in memory and the "
                               "save is retried on the next one")
            return False
        self.written += 1
        if self._failing:
            self._failing = False
            self.log.info(f"checkpoint {self.path} written again after {self.failures} failed save(s)")
        return True
