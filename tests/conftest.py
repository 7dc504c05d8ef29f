"""Shared helpers: random valid inputs for generated functions, and a lambdify reference."""
from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from ftsmc.derive.spec import FunctionSpec, Solve
from ftsmc.runtime import scenario

_SIG = {"sig": lambda x, r: np.sign(x) * np.abs(x) ** r}


def lambdify_spec(spec: FunctionSpec):
    """Evaluate a FunctionSpec with SymPy lambdify (NumPy), Solve by numpy.linalg.solve; the
    spec's auxiliary solves are evaluated first, in order, and passed on as extra arguments."""
    args = [list(p.symbols) for p in spec.inputs]

    cse = (lambda exprs: (list(spec.defs), exprs)) if spec.defs else False

    def part(out, args):
        if isinstance(out, Solve):
            fa = sp.lambdify(args, out.A, modules=[_SIG, "numpy"], cse=cse)
            fb = sp.lambdify(args, out.b, modules=[_SIG, "numpy"], cse=cse)
            return lambda *a: np.linalg.solve(np.array(fa(*a), float), np.array(fb(*a), float))
        f = sp.lambdify(args, out, modules=[_SIG, "numpy"], cse=cse)
        return lambda *a: np.array(f(*a), float).reshape(out.shape)

    lets = []
    for syms, out in spec.solves:
        lets.append(part(out, list(args)))
        args = args + [list(syms)]
    parts = [part(out, args) for _, out in spec.outputs]

    def call(*a):
        vals = [list(map(float, np.ravel(x))) for x in a]
        for f in lets:
            vals.append(list(np.ravel(f(*vals))))
        return [p(*vals) for p in parts]
    return call


def random_inputs(entry: dict, rng: np.random.Generator) -> list[np.ndarray]:
    """Seeded inputs for a manifest entry: joint values in [-1.5, 1.5], parameters near valid defaults."""
    scen = scenario.load()
    cid = entry.get("controller")
    defaults = scenario.controller_values(scen, cid) if cid else {}
    defaults.update(scenario.plant_values(scen) if not cid else {})
    out = []
    for port in entry["inputs"]:
        size = port["shape"][0] * port["shape"][1]
        names = port.get("entries", [])
        if port["name"].startswith("p") or port["name"] == "g":
            given = port.get("defaults") or [None] * len(names)      # URDF defaults, where the manifest has them
            vals = []
            for name, d in zip(names, given):
                base = d if d is not None else defaults.get(name, 9.8 if name == "g" else 1.0)
                vals.append(base * rng.uniform(0.9, 1.1) if d is None or not name.split(".")[-1].startswith(("mc", "I"))
                            else base)
            out.append(np.array(vals))
        elif port["name"] == "tau_max":
            out.append(rng.uniform(0.5, 40.0, size))     # some joints saturate, some do not
        elif port["name"] == "x":
            # k3 entries must stay positive; others are observer states around the velocity scale
            vals = [rng.uniform(5, 20) if n.startswith("k3") else rng.uniform(-2, 2) for n in names]
            out.append(np.array(vals))
        else:
            out.append(rng.uniform(-1.5, 1.5, size))
    return out


@pytest.fixture(scope="session")
def specs():
    """Every FunctionSpec derive-all generates by default, by name."""
    from ftsmc.derive.functions import controller_specs, default_models, dynamics_specs
    out = {}
    for arm, with_ctrl in default_models():
        for s in dynamics_specs(arm) + (controller_specs(arm) if with_ctrl else []):
            out[s.name] = s
    return out


@pytest.fixture(scope="session")
def reference():
    """The lambdify reference evaluator (as a fixture: tests run with --import-mode=importlib)."""
    return lambdify_spec


@pytest.fixture(scope="session")
def inputs():
    """The seeded random-input generator for manifest entries."""
    return random_inputs
