"""Where shipped files (config/, bags/, checkpoints/) are: the source checkout, or share/ once installed."""

from __future__ import annotations

import sys
from pathlib import Path

PACKAGE_ROOT = Path(__file__).resolve().parent.parent


def shipped_path(rel: str) -> Path:
    """A shipped file from the source checkout, or from share/vgsd_ros once installed."""
    for base in (PACKAGE_ROOT, Path(sys.prefix) / "share" / "vgsd_ros"):
        if (base / rel).exists():
            return base / rel
    raise FileNotFoundError(f"{rel}: not found in {PACKAGE_ROOT} or {sys.prefix}/share/vgsd_ros")
