"""Finding a package's shipped files (arena JSONs, params YAMLs) the ROS way.

Installed with colcon, they are under ``share/<package>/config/`` and found through
ament_index_python; in the venv (pip, editable) they are the Python package data in
``<package>/config/``, the fallback.
"""
from __future__ import annotations

from importlib import resources
from pathlib import Path


def config_file(package: str, name: str) -> Path:
    """``share/<package>/config/<name>`` of an installed package, else the package data; the path
    returned may not exist if neither has the file (the caller's error then names it)."""
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    except ImportError:
        pass
    else:
        try:
            p = Path(get_package_share_directory(package)) / "config" / name
            if p.is_file():
                return p
        except (PackageNotFoundError, ValueError, LookupError, OSError):  # OSError: no AMENT_PREFIX_PATH
            pass
    return Path(str(resources.files(package) / "config" / name))
