"""Baked dynamics (issue 19): a robot's functions with its parameters folded in as constants.

For a fixed model (trajectory optimisation, MPC) the inertial and friction parameters are numbers:
the spec keeps its straight-line program and lists them as constants, CasADi folds every operation
on numbers alone as it translates the program (the last body's inertia, sums of masses, products
with the zeros and ones of the inertias), and only q, q', tau (or a) remain inputs. A URDF robot's
are derived from its reduced chain (frames slid along their axes, inertial parameters regrouped:
:mod:`~ftsmc.derive.robots.reduced`), the same dynamics in fewer operations. ``ftsmc new`` and
``derive-all --urdf FILE --bake`` call :func:`baked_specs` with the values to fold in.
"""
from __future__ import annotations

import math
from dataclasses import replace

from .derivatives import dforward_spec, dinverse_spec
from .functions import fewest, forward_spec, inverse_spec, made_once, matrix_specs
from .robots import ModelError, RobotModel
from .robots.reduced import reduced
from .spec import FunctionSpec


def parameter_values(robot: RobotModel, values: dict | None = None) -> dict[str, float]:
    """Every arm and friction parameter of ``robot`` with its value: ``values`` over the robot's
    defaults (URDF: the file's inertias and friction, g = 9.81, vs = 0.05). Refuses unknown names,
    non-finite values and parameters left without one."""
    names = [s.name for s in robot.params + robot.friction_params]
    values = dict(values or {})
    unknown = sorted(set(values) - set(names))
    if unknown:
        raise ModelError(f"bake: {unknown[0]} is not a parameter of {robot.name} (have {', '.join(names)})")
    out = {}
    for name in names:
        v = values.get(name, robot.defaults.get(name))
        if v is None:
            raise ModelError(f"bake: parameter {name} of {robot.name} has no value (give it)")
        try:
            v = float(v)
        except (TypeError, ValueError):
            raise ModelError(f"bake: parameter {name} must be a number (got {v!r})") from None
        if not math.isfinite(v):
            raise ModelError(f"bake: parameter {name} must be finite (got {v})")
        out[name] = v
    return out


def bake(spec: FunctionSpec, values: dict[str, float], name: str) -> FunctionSpec:
    """``spec`` named ``name`` with its input ports whose entries ``values`` names all (p_arm,
    p_friction) replaced by those numbers (:attr:`FunctionSpec.constants`)."""
    baked = [p for p in spec.inputs if p.symbols and all(s.name in values for s in p.symbols)]
    constants = tuple((s, values[s.name]) for p in baked for s in p.symbols)
    return replace(spec, name=name, doc=spec.doc + " Parameters baked in (manifest models.<model>.baked).",
                   inputs=tuple(p for p in spec.inputs if p not in baked), constants=spec.constants + constants)


def baked_specs(robot: RobotModel, values: dict | None = None) -> list[FunctionSpec]:
    """forward, inverse, mass, coriolis, gravity, dforward and dinverse of ``robot`` with its
    parameters (:func:`parameter_values` of ``values``) baked in, named ``<model>_baked_<kind>``;
    the forward dynamics in whichever form (composite-rigid-body solve, factored from the tip, or
    articulated-body recursion) has fewer instructions once baked. A URDF robot's are derived from
    its :func:`~ftsmc.derive.robots.reduced.reduced` chain (the same dynamics in fewer operations);
    a spec ``dynamics_specs`` already derived is not derived again (:func:`made_once`)."""
    vals = parameter_values(robot, values)
    robot = reduced(robot) if robot.source == "urdf" else robot
    specs = [made_once(inverse_spec, robot), *matrix_specs(robot), made_once(dforward_spec, robot),
             made_once(dinverse_spec, robot)]
    forms = [forward_spec(robot, form="crba", order="tip")]
    forms += [forward_spec(robot, form="aba")] if robot.source == "urdf" else []
    name = lambda spec: f"{robot.name}_baked_{spec.name.rsplit('_', 1)[1]}"                      # noqa: E731
    return [fewest([bake(f, vals, name(f)) for f in forms])] + [bake(s, vals, name(s)) for s in specs]
