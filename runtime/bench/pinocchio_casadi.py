"""Pinocchio's algorithms on CasADi SX, the strongest contender of the robots' dynamics (issue 19).

``csrc/bench_pinocchio_casadi.cpp`` instantiates Pinocchio's ``aba``, ``rnea``,
``computeABADerivatives`` and ``computeRNEADerivatives`` on ``casadi::SX`` (headers of the pin
wheel, CasADi's C++ API and libcasadi from the casadi wheel; built once and cached) for a chain
given as the manifest's plain data, with the inertias and g as constants of the model
(``*_baked``) and as the symbols ``p_arm``, and saves them as CasADi Functions. Here they get the
friction of the generated functions (Fc tanh(q'/vs) + Fv q' off tau, its derivative in dq''/dq')
and are re-made with ``cse`` like every derive-all function, so their C comes from the same
generator, emitted as ours is (:func:`~.harness.codegen_c`). Nothing of Pinocchio is
committed: only this harness, which includes its headers.
"""
from __future__ import annotations

import hashlib
import subprocess
from pathlib import Path

import casadi as ca
import numpy as np

from ..build import BuildError
from .pinocchio_planar import build_pinocchio_harness
from .spatial import friction_torque

_TYPES = {"revolute": 0, "prismatic": 1}
NAMES = ("aba", "rnea", "aba_derivatives", "rnea_derivatives")


def chain_text(chain: list[dict], p_arm, gravity) -> str:
    """The generator's input: n; per joint type, R (row-major), p, axis; p_arm; gravity."""
    num = lambda xs: " ".join(repr(float(x)) for x in np.ravel(xs))             # noqa: E731
    lines = [str(len(chain))] + [f"{_TYPES[j['type']]} {num(j['R'])} {num(j['p'])} {num(j['axis'])}" for j in chain]
    return "\n".join(lines + [num(p_arm), num(gravity)]) + "\n"


def generate(chain: list[dict], p_arm, gravity, work: Path) -> dict[str, ca.Function]:
    """Pinocchio's functions on SX for the chain (inputs as in the C++ file's header), by name
    (``aba``, ``aba_baked``, ...); BuildError when the generator cannot be built or run."""
    exe = build_pinocchio_harness("bench_pinocchio_casadi.cpp", casadi=True)
    text = chain_text(chain, p_arm, gravity)
    folder = Path(work) / f"pinocchio-casadi-{hashlib.sha256(text.encode()).hexdigest()[:12]}"
    folder.mkdir(parents=True, exist_ok=True)
    paths = {f"{k}{b}": folder / f"{k}{b}.casadi" for k in NAMES for b in ("", "_baked")}
    if not all(p.is_file() for p in paths.values()):           # once per chain and work folder
        (folder / "chain.txt").write_text(text)
        proc = subprocess.run([str(exe), str(folder / "chain.txt"), str(folder)], capture_output=True, text=True)
        if proc.returncode != 0:
            raise BuildError(f"Pinocchio on CasADi failed: {(proc.stderr.strip() or 'no message').splitlines()[-1]}")
    return {k: ca.Function.load(str(p)) for k, p in paths.items()}


def _friction(dq, pf, n: int, index):
    """F(q') and the diagonal of dF/dq' (SX)."""
    F = friction_torque(dq, pf, n, index)
    return F, ca.diag(ca.jacobian(F, dq))


def forward(funcs: dict, n: int, name: str, friction_index, baked_pf=None) -> ca.Function:
    """Pinocchio's aba with the friction taken off tau: (q, dq, tau, p_arm, p_friction) -> ddq, or
    with ``baked_pf`` (the baked friction values) the baked aba (q, dq, tau) -> ddq."""
    q, dq, tau = (ca.SX.sym(k, n) for k in ("q", "dq", "tau"))
    if baked_pf is None:
        p, pf = ca.SX.sym("p_arm", 10 * n + 1), ca.SX.sym("p_friction", 2 * n + 1)
        F = friction_torque(dq, pf, n, friction_index)
        return ca.Function(name, [q, dq, tau, p, pf], [funcs["aba"](q, dq, tau - F, p)],
                           ["q", "dq", "tau", "p_arm", "p_friction"], ["ddq"], {"cse": True})
    F = friction_torque(dq, ca.DM(baked_pf), n, friction_index)
    return ca.Function(name, [q, dq, tau], [funcs["aba_baked"](q, dq, tau - F)], ["q", "dq", "tau"], ["ddq"], {"cse": True})


def dforward(funcs: dict, n: int, name: str, friction_index, baked_pf=None) -> ca.Function:
    """computeABADerivatives with the friction: (q, dq, tau[, p_arm, p_friction]) -> q'', dq''/dq,
    dq''/dq' (minus N^-1 dF/dq'), dq''/dtau; ``baked_pf`` as in :func:`forward`."""
    q, dq, tau = (ca.SX.sym(k, n) for k in ("q", "dq", "tau"))
    if baked_pf is None:
        p, pf = ca.SX.sym("p_arm", 10 * n + 1), ca.SX.sym("p_friction", 2 * n + 1)
        ins, names, extra = [q, dq, tau, p, pf], ["q", "dq", "tau", "p_arm", "p_friction"], [p]
        F, dF = _friction(dq, pf, n, friction_index)
        f = funcs["aba_derivatives"]
    else:
        ins, names, extra = [q, dq, tau], ["q", "dq", "tau"], []
        F, dF = _friction(dq, ca.DM(baked_pf), n, friction_index)
        f = funcs["aba_derivatives_baked"]
    ddq, d_dq, d_dv, d_dtau = f(q, dq, tau - F, *extra)
    return ca.Function(name, ins, [ddq, d_dq, d_dv - ca.mtimes(d_dtau, ca.diag(dF)), d_dtau], names,
                       ["ddq", "ddq_dq", "ddq_ddq", "ddq_dtau"], {"cse": True})


def dinverse(funcs: dict, n: int, name: str, baked: bool) -> ca.Function:
    """computeRNEADerivatives: (q, dq, a[, p_arm]) -> dtau/dq, dtau/dq', dtau/da."""
    q, dq, a = (ca.SX.sym(k, n) for k in ("q", "dq", "a"))
    ins = [q, dq, a] + ([] if baked else [ca.SX.sym("p_arm", 10 * n + 1)])
    f = funcs["rnea_derivatives_baked" if baked else "rnea_derivatives"]
    return ca.Function(name, ins, f.call(ins), ["q", "dq", "a"] + ([] if baked else ["p_arm"]),
                       ["dtau_dq", "dtau_ddq", "dtau_da"], {"cse": True})
