"""Where robots come from: every source produces one :class:`RobotModel`.

- :func:`planar_arm` — the planar n-link family of SPEC §1 (the paper's arm is ``planar_arm(2)``);
- :func:`from_urdf` — any serial chain of a URDF file (SPEC §8);
- :func:`shipped` — the URDFs this package ships (``urdf/``: UR5, Franka Panda; sources and
  licences in ``urdf/SOURCES.md``) with the options ``derive-all`` uses for them.

Downstream (surfaces, controllers, code generation) sees only :class:`RobotModel`.
"""
from __future__ import annotations

from importlib import resources

from .model import Body, Chain, Joint, ModelError, RobotModel
from .planar import MAX_LINKS, model_name, planar_arm, planar_params
from .urdf import MAX_JOINTS, from_urdf

# name -> (file in urdf/, tip link, locked joints): the default set of derive-all
SHIPPED = {
    "ur5": ("ur5.urdf", None, {}),
    "panda": ("panda.urdf", "panda_hand", {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}),
}


def shipped_path(name: str):
    return resources.files(__name__) / "urdf" / SHIPPED[name][0]


def shipped(name: str) -> RobotModel:
    """One of the shipped robots (:data:`SHIPPED`), as ``derive-all`` generates it."""
    if name not in SHIPPED:
        raise ModelError(f"no shipped robot {name!r} (have {', '.join(SHIPPED)})")
    _, tip, lock = SHIPPED[name]
    return from_urdf(shipped_path(name), name=name, tip=tip, lock=lock)


__all__ = ["Body", "Chain", "Joint", "ModelError", "RobotModel", "planar_arm", "planar_params", "from_urdf", "shipped",
           "SHIPPED", "MAX_LINKS", "MAX_JOINTS", "model_name"]
