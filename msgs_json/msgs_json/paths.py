"""Whether a folder or a file can be made where the user asked, checked before any work starts. No ROS."""
from __future__ import annotations

import os


def folder_problem(path: str) -> str | None:
    """Why ``path`` cannot be (made) a writable folder, or None: it, or the nearest part of it that exists, is a
    file, or that part is not writable."""
    p = os.path.abspath(path)
    while not os.path.exists(p):
        p = os.path.dirname(p)
    if not os.path.isdir(p):
        return "is a file, not a folder" if p == os.path.abspath(path) else f"{p} is a file, not a folder"
    if not os.access(p, os.W_OK | os.X_OK):
        return f"{p} is not writable"
    import tempfile
    try:  # os.access says yes to root everywhere: make (and remove) a folder there to be sure
        os.rmdir(tempfile.mkdtemp(prefix=".socbots-probe-", dir=p))
    except OSError as exc:
        return f"nothing can be made in {p} ({exc.strerror})"
    return None


def file_problem(path: str) -> str | None:
    """Why a file cannot be written at ``path``, or None ('' too: no file asked for). Missing folders count as
    makeable: the writer makes them."""
    if not path:
        return None
    target = os.path.abspath(path)
    if os.path.isdir(target):
        return f"{path} is a folder, not a file"
    folder = os.path.dirname(target)
    why = folder_problem(folder)
    return None if why is None else f"{path} cannot be made ({folder}: {why})"
