"""Where the package's run-time files are (structure, sequence, scenes, launch config):
the one lookup every default path is built with.

The files are found next to the code that runs, so code and data always come from the same
install: run from the source tree (pip editable install, tests, colcon --symlink-install), the
tree's config/; installed (colcon's ament_python install, pip into a venv), the config/ of the
share/deploy_ros/ that setup.py's data_files put beside lib/ in the same prefix. Not the ament
index: AMENT_PREFIX_PATH can name another install than the one running, or be unset (pip).
Pure: no ROS.
"""
from __future__ import annotations

from functools import lru_cache
from pathlib import Path

PACKAGE = "deploy_ros"
_PACKAGE_DIR = Path(__file__).resolve().parents[1]


def _candidates() -> list[Path]:
    """config/ of the source tree, then share/deploy_ros/config of each enclosing prefix."""
    source = _PACKAGE_DIR.parent
    found = [source / "config"] if (source / "package.xml").is_file() else []
    return found + [prefix / "share" / PACKAGE / "config" for prefix in _PACKAGE_DIR.parents]


@lru_cache(maxsize=1)
def config_dir() -> Path:
    """The package's config directory; FileNotFoundError naming where it looked if it has none
    (installed without setup.py's data_files)."""
    candidates = _candidates()
    for directory in candidates:
        if directory.is_dir():
            return directory
    raise FileNotFoundError(f"{PACKAGE} at {_PACKAGE_DIR} has no config directory; looked in "
                            + ", ".join(str(d) for d in candidates))


def config_path(name: str) -> Path:
    """A file of the package's config directory (config/<name> in the source tree)."""
    return config_dir() / name
