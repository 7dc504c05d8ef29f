"""Shared helpers: random valid inputs for generated functions, and a lambdify reference."""
from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from ftsmc.derive.spec import FunctionSpec, Solve
from ftsmc.runtime import scenario

_SIG = {"sig": lambda x, r: np.sign(x) * np.abs(x) ** r}


def urdf_as_meant(urdf: Path, out_dir: Path) -> Path:
    """A copy of ``urdf`` for Pinocchio to parse, every ``rpy`` angle that ROS rounds from a multiple
    of pi/2 (1.57079632679, 3.14159265359: 10 decimals or more, within 1e-11) written as the nearest
    double of that multiple: the file as ftsmc reads it (``exact.right_angles``)."""
    def angle(word: str) -> str:
        x, decimals = float(word), len(word.split(".")[1]) if "." in word else 0
        k = round(x / (math.pi / 2))
        return repr(k * math.pi / 2) if decimals >= 10 and abs(x - k * math.pi / 2) < 1e-11 else word
    text = re.sub(r'rpy="([^"]*)"', lambda m: 'rpy="' + " ".join(angle(w) for w in m.group(1).split()) + '"',
                  Path(urdf).read_text())
    out = Path(out_dir) / Path(urdf).name
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    return out


@pytest.fixture(scope="session")
def as_meant():
    """:func:`urdf_as_meant`, for tests that give Pinocchio a URDF ftsmc reads."""
    return urdf_as_meant


def lambdify_spec(spec: FunctionSpec):
    """Evaluate a FunctionSpec with SymPy lambdify (NumPy), Solve by numpy.linalg.solve; the
    spec's auxiliary solves are evaluated first, in order, and passed on as extra arguments (with
    the intermediates that do not use them; the outputs see every intermediate). Baked constants
    are one more argument, with their values."""
    consts = [[s for s, _ in spec.constants]] if spec.constants else []
    args = [list(p.symbols) for p in spec.inputs] + consts
    later = {s for syms, _ in spec.solves for s in syms}
    for s, e in spec.defs:
        if e.free_symbols & later:
            later.add(s)
    before = [d for d in spec.defs if d[0] not in later]

    def part(outs, args, defs=tuple(spec.defs)):
        """One lambdify of every matrix of ``outs`` (a Solve: its A and b), the intermediates once."""
        mats = [m for o in outs for m in ((o.A, o.b) if isinstance(o, Solve) else (o,))]
        f = sp.lambdify(args, mats, modules=[_SIG, "numpy"], cse=(lambda e: (list(defs), e)) if defs else False)

        def value(*a):
            got, out = iter(np.array(m, float) for m in f(*a)), []
            for o in outs:
                out.append(np.linalg.solve(next(got), next(got)) if isinstance(o, Solve) else next(got).reshape(o.shape))
            return out
        return value

    lets = []
    for syms, out in spec.solves:
        lets.append(part([out], list(args), before))
        args = args + [list(syms)]
    outputs = part([out for _, out in spec.outputs], args)

    def call(*a):
        vals = [list(map(float, np.ravel(x))) for x in a] + [[float(v) for _, v in spec.constants]] * len(consts)
        for f in lets:
            vals.append(list(np.ravel(f(*vals)[0])))
        return outputs(*vals)
    return call


def random_inputs(entry: dict, rng: np.random.Generator) -> list[np.ndarray]:
    """Seeded inputs for a manifest entry: joint values in [-1.5, 1.5], parameters near valid defaults."""
    scen = scenario.load()
    cid = entry.get("controller")
    defaults = scen.controller_values(cid) if cid else {}
    defaults.update(scen.plant if not cid else {})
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
    from ftsmc.derive.baked import baked_specs
    from ftsmc.derive.cli import DEFAULT_BAKED, default_models
    from ftsmc.derive.functions import controller_specs, dynamics_specs
    out = {}
    for arm, with_ctrl in default_models():
        baked = baked_specs(arm) if arm.name in DEFAULT_BAKED else []
        for s in dynamics_specs(arm) + (controller_specs(arm) if with_ctrl else []) + baked:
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


def sig(x, r):
    return np.sign(x) * np.abs(x) ** r


def numpy_closed_loop(scen, case=1, amp=1.0, chirp=0.0):
    """SPEC §5 with the proposed controller, written from the spec alone (closed-form 2-link arm);
    with ``limits.tau_max`` the applied torque is clipped and drives observer and plant (§9).
    tau_d is SPEC §5's times ``amp``, every phase w t + chirp t^2 / 2; rows: t, q, tau, s, D, D_hat, k3.
    Reads the scenario's TOML data (``scen.raw``), not its parsed values."""
    scen = getattr(scen, "raw", scen)
    tau_max = np.array(scen.get("limits", {}).get("tau_max", [np.inf, np.inf]), float)
    g = scen["gains"]
    h, n_steps = scen["h"], int(round(scen["horizon"] / scen["h"]))

    def arm(m, l, grav):
        m1, m2 = m; l1, l2 = l

        def NBG(q, dq):
            c2, s2 = np.cos(q[1]), np.sin(q[1])
            N = np.array([[(m1 + m2) * l1**2 + m2 * l2**2 + 2 * m2 * l1 * l2 * c2, m2 * l2**2 + m2 * l1 * l2 * c2],
                          [m2 * l2**2 + m2 * l1 * l2 * c2, m2 * l2**2]])
            B = m2 * l1 * l2 * s2 * np.array([[-dq[1], -(dq[0] + dq[1])], [dq[0], 0.0]])
            G = np.array([(m1 + m2) * l1 * grav * np.cos(q[0]) + m2 * l2 * grav * np.cos(q[0] + q[1]),
                          m2 * l2 * grav * np.cos(q[0] + q[1])])
            return N, B, G
        return NBG

    nom = arm(scen["nominal"]["m"], scen["nominal"]["l"], scen["nominal"]["g"])
    tru = arm(scen["plant"]["m"], scen["plant"]["l"], scen["plant"]["g"])
    pl = scen["plant"]
    fric = lambda dq: np.array(pl["Fc"]) * np.tanh(dq / pl["vs"]) + np.array(pl["Fv"]) * dq
    tau_d = lambda t: amp * np.array([0.5 * np.sin(2 * t + chirp * t * t / 2) + 0.3 * np.cos(3 * t + chirp * t * t / 2),
                                      0.4 * np.sin(3 * t + chirp * t * t / 2) + 0.2])
    ref = lambda t: (np.array([np.sin(t), np.cos(t)]), np.array([np.cos(t), -np.sin(t)]), np.array([-np.sin(t), -np.cos(t)]))

    def accel(NBG, q, dq, tau, with_friction):
        N, B, G = NBG(q, dq)
        return np.linalg.solve(N, tau - B @ dq - G - (fric(dq) if with_friction else 0.0))

    c = scen["cases"][case - 1]
    q, dq = np.array(c["q0"], float), np.array(c["dq0"], float)
    z1, z2, k3, uf = dq.copy(), np.zeros(2), np.full(2, g["k3"]), np.zeros(2)
    rows = []
    for k in range(n_steps):
        t = k * h
        qd, dqd, ddqd = ref(t)
        e1, e2 = q - qd, dq - dqd
        s = np.arctan(e1) + g["lam1"] * sig(e1, g["a"]) + g["lam2"] * sig(e2, g["b"])
        u_eq = -(1 / (g["lam2"] * g["b"])) * sig(e2, 2 - g["b"]) * (1 / (1 + e1**2) + g["lam1"] * g["a"] * np.abs(e1) ** (g["a"] - 1))
        u_r = -g["kap1"] * sig(s, g["nu1"]) - g["kap2"] * sig(s, g["nu2"])
        u = ddqd - z2 + u_eq + u_r
        N0, B0, G0 = nom(q, dq)
        tau = np.clip(N0 @ u + B0 @ dq + G0, -tau_max, tau_max)
        D = accel(tru, q, dq, tau + tau_d(t), True) - accel(nom, q, dq, tau, False)
        rows.append(np.concatenate([[t], q, tau, s, D, z2, k3]))
        # observer and adaptation: one explicit Euler step with tau
        f0 = accel(nom, q, dq, tau, False)
        eta = dq - z1
        dz1 = f0 + z2 + g["k1"] * sig(eta, 0.5) + g["k2"] * sig(eta, 1.5)
        dz2 = k3 * np.sign(eta) + g["k4"] * eta + g["k5"] * sig(eta, 2)
        duf = (k3 * np.sign(eta) - uf) / g["tau_f"]
        delta = k3 - np.abs(uf) / g["beta_a"] - g["upsilon_a"]
        dk3 = -(g["rho0"] + g["rho1"] * np.abs(delta) ** g["c1"] + g["rho2"] * np.abs(delta) ** g["c2"]) * np.sign(delta)
        z1, z2, uf = z1 + h * dz1, z2 + h * dz2, uf + h * duf
        k3 = np.maximum(k3 + h * dk3, g["k3_min"])
        # plant: RK4 with tau held
        f = lambda tt, qq, vv: accel(tru, qq, vv, tau + tau_d(tt), True)
        a1 = f(t, q, dq); v1 = dq
        a2 = f(t + h / 2, q + h / 2 * v1, dq + h / 2 * a1); v2 = dq + h / 2 * a1
        a3 = f(t + h / 2, q + h / 2 * v2, dq + h / 2 * a2); v3 = dq + h / 2 * a2
        a4 = f(t + h, q + h * v3, dq + h * a3); v4 = dq + h * a3
        q = q + h / 6 * (v1 + 2 * v2 + 2 * v3 + v4)
        dq = dq + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
    return np.array(rows)


@pytest.fixture(scope="session")
def numpy_loop():
    """The independent NumPy closed loop of SPEC §5 (proposed controller)."""
    return numpy_closed_loop


# An arm of our own: three joints (the last prismatic), an iiwa-style massless base link that
# carries rotational inertia (its inertia never enters the dynamics), a fixed tool.
OWN = """<?xml version="1.0"?>
<robot name="own-arm">
  <link name="base"><inertial><origin xyz="-0.1 0 0.07"/><mass value="0"/>
    <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.06" iyz="0" izz="0.03"/></inertial></link>
  <link name="l1"><inertial><origin xyz="0 0 0.15"/><mass value="3.0"/>
    <inertia ixx="0.03" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="0.01"/></inertial></link>
  <link name="l2"><inertial><origin xyz="0.2 0 0"/><mass value="2.0"/>
    <inertia ixx="0.005" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial></link>
  <link name="l3"><inertial><origin xyz="0.05 0 0"/><mass value="0.8"/>
    <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.002"/></inertial></link>
  <link name="tool"><inertial><mass value="0.2"/>
    <inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial></link>
  <joint name="yaw" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.1"/>
    <axis xyz="0 0 1"/><limit effort="60" velocity="2" lower="-2.5" upper="2.5"/><dynamics damping="0.1" friction="0.2"/></joint>
  <joint name="pitch" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0 0 0.3" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/><limit effort="40" velocity="2" lower="-1.5" upper="1.5"/></joint>
  <joint name="slide" type="prismatic"><parent link="l2"/><child link="l3"/><origin xyz="0.4 0 0"/>
    <axis xyz="1 0 0"/><limit effort="80" velocity="0.5" lower="0" upper="0.3"/></joint>
  <joint name="tool_fix" type="fixed"><parent link="l3"/><child link="tool"/><origin xyz="0.1 0 0"/></joint>
</robot>
"""


@pytest.fixture(scope="session")
def own_arm(tmp_path_factory):
    """`ftsmc new` of the arm above without tuning (the paper's gains): (folder, its stdout)."""
    import subprocess
    import sys
    tmp = tmp_path_factory.mktemp("own")
    (tmp / "own.urdf").write_text(OWN)
    r = subprocess.run([sys.executable, "-m", "ftsmc.runtime.cli", "new", str(tmp / "arm"), "--urdf",
                        str(tmp / "own.urdf"), "--no-tune"], capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr
    return tmp / "arm", r.stdout


@pytest.fixture
def package_copy(tmp_path, monkeypatch):
    """A copy of the package's generated/ and robots/ (tmp/generated, tmp/robots) that the runtime
    reads instead (caches cleared before and after): tests may tamper with it."""
    import shutil
    from ftsmc.runtime import build, simulate
    shutil.copytree(build.generated_dir(), tmp_path / "generated")
    shutil.copytree(build.robots_dir(), tmp_path / "robots", ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(build, "generated_dir", lambda: tmp_path / "generated")
    monkeypatch.setattr(build, "robots_dir", lambda: tmp_path / "robots")
    for f in (build.package, simulate._loop_lib):
        f.cache_clear()
    yield tmp_path
    for f in (build.package, simulate._loop_lib):
        f.cache_clear()
