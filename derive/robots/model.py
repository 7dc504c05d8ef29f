"""The one robot-model type every robot source produces and everything downstream consumes."""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import sympy as sp


class ModelError(ValueError):
    """An invalid robot description (names the element or parameter and the violated condition)."""


@dataclass(frozen=True)
class Joint:
    """A movable joint: its frame sits at (R, p) in the parent body's frame; q moves along ``axis``."""

    name: str
    type: str                               # "revolute" or "prismatic"
    R: tuple                                # 3 rows of 3 entries (SymPy numbers or symbols)
    p: tuple                                # 3 entries
    axis: tuple                             # unit vector in the joint frame


@dataclass(frozen=True)
class Body:
    """Inertia of the body moved by one joint, in that joint's frame: mass, first moment m c and
    rotational inertia about the frame's origin (entries are SymPy expressions of the parameters)."""

    name: str
    m: sp.Expr
    mc: tuple
    I: tuple                                # 3 x 3, symmetric


@dataclass(frozen=True)
class Chain:
    """A serial kinematic chain, root to tip; gravity is ``g`` along the unit vector ``down`` of the root."""

    joints: tuple[Joint, ...]
    bodies: tuple[Body, ...]
    down: tuple
    g: sp.Symbol


@dataclass(frozen=True)
class RobotModel:
    """Symbolic dynamics ``N(q) q'' + B(q, q') q' + G(q) + F(q') = tau`` of one serial arm.

    ``params``: the ordered arm parameters (SPEC §7 names for the planar family, SPEC §8 per-body
    inertial entries then ``g`` for URDF robots); ``friction_params`` those of
    ``F = Fc tanh(q'/vs) + Fv q'``. ``defs`` are the intermediates (``derive.program``) that the
    expressions ``N, B, G, h = B q' + G, T, V`` may use."""

    name: str
    source: str                             # "planar" or "urdf"
    joints: tuple[str, ...]
    q: tuple[sp.Symbol, ...]
    dq: tuple[sp.Symbol, ...]
    params: tuple[sp.Symbol, ...]
    friction_params: tuple[sp.Symbol, ...]
    F: sp.Matrix
    chain: Chain
    defs: tuple
    T: sp.Expr
    V: sp.Expr
    N: sp.Matrix
    B: sp.Matrix
    G: sp.Matrix
    h: sp.Matrix
    defaults: dict = field(default_factory=dict)        # parameter name -> default value
    info: dict = field(default_factory=dict)            # plain data for the manifest (chain, limits, ...)
    files: dict = field(default_factory=dict)           # extra files for generated/<name>/ (the URDF)

    @property
    def n(self) -> int:
        return len(self.q)

    @property
    def point_mass(self) -> bool:
        return bool(self.info.get("point_mass", False))

    @cached_property
    def shared(self) -> dict:
        """Derivations that several of this robot's functions reuse, filled where they are made
        (:func:`~ftsmc.derive.spatial.inverse_dynamics`); not part of the model's value."""
        return {}


def friction(joint_names: list[str], dq, planar: bool):
    """``F = Fc tanh(q'/vs) + Fv q'`` per joint, parameters ``Fc, vs, Fv`` in that order."""
    n = len(dq)
    if planar:
        Fc = tuple(sp.Symbol(f"Fc{i + 1}", nonnegative=True) for i in range(n))
        Fv = tuple(sp.Symbol(f"Fv{i + 1}", nonnegative=True) for i in range(n))
    else:
        Fc = tuple(sp.Symbol(f"Fc.{j}", nonnegative=True) for j in joint_names)
        Fv = tuple(sp.Symbol(f"Fv.{j}", nonnegative=True) for j in joint_names)
    vs = sp.Symbol("vs", positive=True)
    F = sp.Matrix([Fc[i] * sp.tanh(dq[i] / vs) + Fv[i] * dq[i] for i in range(n)])
    return Fc + (vs,) + Fv, F
