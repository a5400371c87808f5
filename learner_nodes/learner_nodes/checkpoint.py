"""Learner checkpoint files (``learner_state`` JSON): written atomically, read with validation. No ROS.

A file that cannot be read back is moved aside to ``<path>.unreadable`` (never overwritten), and
the learner starts fresh.
"""
from __future__ import annotations

import json
import os

from msgs_json import codec


def save(path: str, state: dict) -> None:
    """Write ``state`` so that a crash mid-write never leaves a torn checkpoint."""
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        json.dump(state, f)
    os.replace(tmp, path)


def load(path: str) -> tuple[dict | None, str | None]:
    """(state, None) if ``path`` holds a valid learner_state; (None, None) if there is no file;
    (None, message) if it was unreadable (then it is kept as ``<path>.unreadable``)."""
    if not path or not os.path.exists(path):
        return None, None
    try:
        with open(path, "rb") as f:
            return codec.decode("learner_state", f.read(), topic=path), None
    except (OSError, ValueError) as exc:
        kept = path + ".unreadable"
        os.replace(path, kept)
        return None, f"checkpoint {path} unreadable ({exc}); kept as {kept}"
