"""Look up a robot model by its ``[robot] model`` key.

The entries are defined in :mod:`~ndi_studio.robots.abb`; adding a robot is adding an
entry there (and its URDF in ``ndi_studio/data``).
"""

from __future__ import annotations

from ..errors import NdiError
from .abb import IRB120, IRB1200_5_90
from .spec import RobotSpec

_ENTRIES: tuple[RobotSpec, ...] = (IRB120, IRB1200_5_90)


def model_names() -> tuple[str, ...]:
    """The ``[robot] model`` keys the registry knows, in registry order."""
    return tuple(s.model for s in _ENTRIES)


def robot_spec(model: str) -> RobotSpec:
    """The entry of ``model`` (case-insensitive); NdiError naming the known models."""
    key = str(model).strip().lower()
    for s in _ENTRIES:
        if s.model == key:
            return s
    names = ", ".join(f'"{n}"' for n in model_names())
    raise NdiError(f"[robot] model = {model!r} is not a robot NDI Studio knows",
                   f"use one of {names} in the cell file's [robot] section")
