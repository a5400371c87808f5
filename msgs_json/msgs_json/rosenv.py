"""The one place that keeps DDS traffic on this machine.

Every entry point and every test calls :func:`ensure_local_dds` before rclpy is
initialised; every child process is started with :func:`child_env`.
"""
from __future__ import annotations

import os

DISCOVERY_VAR = "ROS_AUTOMATIC_DISCOVERY_RANGE"
LOCALHOST = "LOCALHOST"


# Fast DDS reads its XML profiles from the first of these that is set (FASTDDS_: Fast DDS 3)
PROFILES_VARS = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")


def profiles_file() -> str:
    """SocBots' Fast DDS profile (``config/fastdds_profiles.xml``: a 1 ms reliable-writer heartbeat, answered at once)."""
    return os.path.join(os.path.dirname(os.path.abspath(__file__)), "config", "fastdds_profiles.xml")


def ensure_local_dds(environ: "os._Environ[str] | dict[str, str] | None" = None) -> str:
    """Set ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST unless the user already set it, and point Fast DDS at
    SocBots' profile unless the user named a profiles file (the robots' side commands are acknowledged within
    about 2 ms instead of Fast DDS's 3 s heartbeat: see that file).

    Returns the discovery range in force.
    """
    env = os.environ if environ is None else environ
    if not env.get(DISCOVERY_VAR):
        env[DISCOVERY_VAR] = LOCALHOST
    if not any(env.get(v) for v in PROFILES_VARS):
        env[PROFILES_VARS[0]] = profiles_file()
    return env[DISCOVERY_VAR]


def child_env(extra: dict[str, str] | None = None) -> dict[str, str]:
    """A copy of this process's environment for a child process, DDS kept local."""
    env = dict(os.environ)
    ensure_local_dds(env)
    env.setdefault("PYTHONUNBUFFERED", "1")
    # a child that dies of a fatal signal (SIGSEGV in a C extension, SIGABRT) prints every thread's Python stack to
    # its stderr, i.e. into its log, instead of vanishing with only an exit status
    env.setdefault("PYTHONFAULTHANDLER", "1")
    if extra:
        env.update(extra)
    return env


def split_ros_args(argv: list[str]) -> tuple[list[str], list[str]]:
    """(program arguments, ``--ros-args ...``): what goes to argparse and what goes to rclpy, as ``ros2 run`` passes it."""
    argv = list(argv)
    if "--ros-args" not in argv:
        return argv, []
    i = argv.index("--ros-args")
    return argv[:i], argv[i:]


def supervised_child():
    """A ``preexec_fn`` for a child process that this one supervises and stops with a signal.

    - The kernel sends the child SIGTERM when its parent dies (``PR_SET_PDEATHSIG``), so a launcher killed
      with SIGKILL leaves no children running; SIGTERM ends a robot with its final checkpoint (Linux only).
    - SIGINT and SIGTERM start at their defaults in the child, as in a terminal's foreground job. A shell
      without job control starts a background command (``socbots run ... &`` in a script, a CI runner) with
      SIGINT ignored, and every child inherits that across exec: a Python child then never raises
      KeyboardInterrupt, so the SIGINT that stops it (the launcher's stop, a test's Ctrl-C) did nothing
      until the grace period's SIGKILL.
    """
    import ctypes
    import signal
    try:
        prctl = ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):
        prctl = None
    parent = os.getpid()
    stops = (signal.SIGINT, signal.SIGTERM)

    def preexec():  # runs in the child between fork and exec: no imports, no locks
        for s in stops:
            signal.signal(s, signal.SIG_DFL)
        if prctl is not None:
            prctl(1, int(signal.SIGTERM))  # PR_SET_PDEATHSIG
            if os.getppid() != parent:  # the parent died before prctl took effect
                os._exit(1)
    return preexec


def clean_stale_fastdds_shm(folder: str = "/dev/shm") -> list[str]:
    """Remove Fast DDS shared-memory files that no live process holds; returns what was removed.

    Fast DDS keeps an exclusive ``flock`` on ``<segment>_el`` for as long as a participant uses the segment,
    so a lock we can take marks the segment (and its ``_el``/``_sl`` files and port mutex) as left behind by
    a killed process. Segments without an ``_el`` file are left alone.
    """
    import fcntl
    import glob
    removed: list[str] = []
    for el in sorted(glob.glob(os.path.join(folder, "fastrtps_*_el"))):
        base = el[: -len("_el")]
        try:
            fd = os.open(el, os.O_RDWR)
        except OSError:
            continue
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:  # held: a live participant
            os.close(fd)
            continue
        try:
            name = os.path.basename(base)
            for f in (base, base + "_sl", os.path.join(folder, f"sem.{name}_mutex"), el):
                try:
                    os.unlink(f)
                    removed.append(f)
                except FileNotFoundError:
                    pass
                except OSError:
                    pass
        finally:
            os.close(fd)
    return removed
