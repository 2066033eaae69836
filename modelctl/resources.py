"""Where the shipped robot descriptions live (``urdf/`` at the top of the project)."""

from __future__ import annotations

import os
from pathlib import Path

from modelctl.errors import URDFError

#: URDF of the slave arm and of the master, as shipped.
ARM_URDF = "schunk_5dof.urdf"
OMNI_URDF = "phantom_omni.urdf"


def urdf_dir() -> Path:
    """The shipped ``urdf/`` folder (``MODELCTL_URDF_DIR`` overrides it)."""
    env = os.environ.get("MODELCTL_URDF_DIR")
    return Path(env) if env else Path(__file__).resolve().parents[1] / "urdf"


def shipped_urdf(name: str) -> Path:
    path = urdf_dir() / name
    if not path.is_file():
        raise URDFError(f"the shipped {name} is not at {path}; pass --urdf PATH or set "
                        "MODELCTL_URDF_DIR to the project's urdf/ folder")
    return path
