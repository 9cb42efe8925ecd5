"""Where shipped files (config/, bags/, checkpoints/) are: the source checkout, or the package's
share directory once installed (found through the ament index, as `ros2 run` finds packages)."""

from __future__ import annotations

import sys
from pathlib import Path

PACKAGE_ROOT = Path(__file__).resolve().parent.parent
PACKAGE_NAME = "vgsd_ros"


def share_directories() -> list[Path]:
    """The installed share directories of this package: from the ament index (a colcon
    workspace that is sourced), then under this interpreter's prefix (a pip install)."""
    found = []
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

        try:
            found.append(Path(get_package_share_directory(PACKAGE_NAME)))
        except (PackageNotFoundError, OSError):  # not in the index, or no workspace sourced
            pass
    except ImportError:  # no ROS Python packages: a plain pip install
        pass
    found.append(Path(sys.prefix) / "share" / PACKAGE_NAME)
    return found


def shipped_path(rel: str) -> Path:
    """A shipped file from the source checkout, or from an installed share directory."""
    if (PACKAGE_ROOT / rel).exists():  # the checkout first: the index is not asked then
        return PACKAGE_ROOT / rel
    shares = share_directories()
    for base in shares:
        if (base / rel).exists():
            return base / rel
    bases = [PACKAGE_ROOT, *shares]
    raise FileNotFoundError(f"{rel}: not found in {', '.join(str(b) for b in bases)}")


def resolve_shipped(path: str | Path) -> Path:
    """``path`` as given where it exists; a relative path that does not is looked up among the
    shipped files (so a parameter file's ``checkpoints/...`` works from any directory)."""
    p = Path(path)
    if p.exists() or p.is_absolute() or not str(path):
        return p
    try:
        return shipped_path(str(path))
    except FileNotFoundError:
        return p


def default_config_path() -> Path | None:
    """config/pointmass.yaml from a source checkout, or share/vgsd_ros/config once installed."""
    try:
        return shipped_path("config/pointmass.yaml")
    except FileNotFoundError:
        return None
