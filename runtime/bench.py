"""``ftsmc bench``: the generated C against its peers, recorded in BENCHMARKS.md (issue #6).

Five groups of figures, each a median with its min–max over repeats (a benchmark, not a test:
it never fails because the machine is slow):

1. forward dynamics per call, in C and in Python, for the 2-link point-mass arm and a 6-link
   distributed-mass arm: the generated code against a recursive CasADi SX baseline (ABA), against
   Pinocchio's ``aba`` (C++, from the ``pin`` wheel's headers), SymPy ``lambdify(cse=True)`` and
   hand-written NumPy; every contender is checked against the generated code before it is timed;
2. the controller step per call, double and float, for every controller id;
3. the closed loop of SPEC §5 in C, in Python over the compiled functions and in hand NumPy,
   and the whole comparison (7 controllers x 5 cases);
4. ``derive-all`` wall time and generated code size;
5. the firmware figures of :mod:`ftsmc.runtime.firmware_bench`, when it and its tools exist.

C is timed by ``csrc/bench_harness.c`` (``clock_gettime``, many calls per sample, ``-O2``).
SymPy is imported only inside the functions that need it (lambdify, the trig experiment), so
``import ftsmc.runtime.bench`` keeps the runtime free of SymPy.
"""
from __future__ import annotations

import ctypes
import dataclasses
import functools
import hashlib
import importlib
import importlib.metadata
import json
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import time
from importlib import resources
from pathlib import Path

import casadi as ca
import numpy as np

from . import scenario as scenario_mod
from . import simulate
from .build import BuildError, build_shared, cache_dir, compiler, function_entry, generated_dir

CTRL_MODEL = "arm2pm"
DERIVE_ARMS = (2, 3, 4, 6)          # derive-all --arm N:dm timings
FD_MODELS = (("n2", 2, True), ("n6", 6, False))
CHECK_TOL = 1e-10                   # max |a - b| / max(1, max |a|) against the generated code
CODEGEN_OPTS = {"with_header": True, "casadi_int": "int", "casadi_real": "double"}   # as derive/codegen.py
GOALS = {"fd_n2_vs_recursive": 1.0, "fd_n6_vs_recursive": 1.2, "fd_vs_pinocchio": 10.0,
         "loop_c_vs_numpy": 200.0, "derive_default_s": 10.0, "derive_n6_s": 30.0}


class _Modes:
    """Repeats and sizes of a full or a --quick run."""

    def __init__(self, quick: bool):
        self.quick = quick
        self.repeats = 5 if quick else 15             # samples per C timing
        self.sample_s = 0.004 if quick else 0.02      # wall time per C sample
        self.py_repeats = 3 if quick else 7           # samples per Python timing
        self.py_sample_s = 0.02 if quick else 0.1
        self.loop_repeats = 2 if quick else 3
        self.py_loop_steps = 500 if quick else None   # None: the whole horizon
        self.compare_repeats = 1 if quick else 3
        self.derive_repeats = 1 if quick else 3
        self.firmware_samples = 5 if quick else None   # None: firmware_bench's default


def _say(msg: str) -> None:
    print(f"[bench] {msg}", file=sys.stderr, flush=True)


def stats(samples) -> dict:
    """Median and min–max of a list of samples."""
    a = np.asarray(samples, float)
    return {"median": float(np.median(a)), "min": float(a.min()), "max": float(a.max()), "n": int(a.size)}


def not_measured(reason: str) -> dict:
    return {"not_measured": reason}


def measured(fig) -> bool:
    return isinstance(fig, dict) and "median" in fig


# --- machine -----------------------------------------------------------------------------------
def _version(dist: str) -> str | None:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return None


def _first_line(cmd: list[str]) -> str | None:
    try:
        out = subprocess.run(cmd, capture_output=True, text=True, timeout=30).stdout
    except (OSError, subprocess.TimeoutExpired):
        return None
    return out.splitlines()[0].strip() if out else None


def machine() -> dict:
    """CPU, cores, OS and the versions of everything timed."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    os_name = platform.platform()
    try:
        rel = dict(line.split("=", 1) for line in Path("/etc/os-release").read_text().splitlines() if "=" in line)
        os_name = f"{rel.get('PRETTY_NAME', '').strip(chr(34))} (kernel {platform.release()})"
    except OSError:
        pass
    cc = os.environ.get("CC", "gcc")
    return {"cpu": cpu, "cores": os.cpu_count(), "os": os_name, "python": platform.python_version(),
            "numpy": np.__version__, "casadi": ca.__version__, "sympy": _version("sympy"),
            "pinocchio": _version("pin"), "cc": _first_line([cc, "--version"]),
            "cxx": _first_line([os.environ.get("CXX", "g++"), "--version"]),
            "openblas_coretype": os.environ.get("OPENBLAS_CORETYPE")}


# --- C timing harness --------------------------------------------------------------------------
def _csrc() -> Path:
    return Path(str(resources.files("ftsmc.runtime") / "csrc"))


class TimedC:
    """A CasADi-generated C function compiled with ``csrc/bench_harness.c``."""

    def __init__(self, c_file: Path, symbol: str, out_sizes: list[int], precision: str = "double"):
        c_file = Path(c_file)
        self.symbol, self.out_sizes = symbol, list(out_sizes)
        self.dtype = np.float64 if precision == "double" else np.float32
        self.ctype = ctypes.c_double if precision == "double" else ctypes.c_float
        so = build_shared([_csrc() / "bench_harness.c", c_file], [c_file.parent],
                          (f"-DFN={symbol}", f'-DFN_H="{symbol}.h"'), tag=f"bench-{symbol}")
        self._lib = ctypes.CDLL(str(so))
        pp = ctypes.POINTER(ctypes.POINTER(self.ctype))
        self._lib.bench_call.argtypes = [pp, pp]
        self._lib.bench_time.argtypes = [pp, pp, ctypes.c_long, ctypes.c_int, ctypes.POINTER(ctypes.c_double)]
        self._keep = []

    def _ptrs(self, inputs):
        ptr = ctypes.POINTER(self.ctype)
        ins = [np.ascontiguousarray(np.asarray(x, self.dtype).ravel()) for x in inputs]
        ins = [a if a.size else np.zeros(1, self.dtype) for a in ins]
        outs = [np.zeros(max(1, k), self.dtype) for k in self.out_sizes]
        arg = (ptr * len(ins))(*[a.ctypes.data_as(ptr) for a in ins])
        res = (ptr * len(outs))(*[o.ctypes.data_as(ptr) for o in outs])
        self._keep = [ins, outs, arg, res]
        return arg, res, outs

    def __call__(self, *inputs) -> list[np.ndarray]:
        arg, res, outs = self._ptrs(inputs)
        if self._lib.bench_call(arg, res):
            raise RuntimeError(f"{self.symbol} returned an error")
        return [o[:k].astype(float) for o, k in zip(outs, self.out_sizes)]

    def sampler(self, inputs, sample_s: float) -> "Sampler":
        """One sample = ``n_calls`` calls in C (about ``sample_s`` of wall time), ns per call."""
        arg, res, _ = self._ptrs(inputs)
        keep = self._keep
        ns = (ctypes.c_double * 1)()
        self._lib.bench_time(arg, res, 2000, 1, ns)                  # warm-up and calibration
        n_calls = max(1000, int(sample_s * 1e9 / max(ns[0], 0.1)))

        def one() -> float:
            keep  # the input and output arrays live as long as the sampler
            self._lib.bench_time(arg, res, n_calls, 1, ns)
            return ns[0]
        return Sampler(one, n_calls)


class Sampler:
    """A timing sample source: ``one()`` returns ns per call over ``n_calls`` calls."""

    def __init__(self, one, n_calls: int):
        self.one, self.n_calls = one, n_calls


def python_sampler(fn, args, sample_s: float) -> Sampler:
    """A Python callable timed by ``time.perf_counter_ns`` around a loop of calls."""
    fn(*args)
    t0, k = time.perf_counter(), 0
    while time.perf_counter() - t0 < sample_s / 4 or k < 3:
        fn(*args)
        k += 1
    n_calls = max(3, 4 * k)

    def one() -> float:
        t0 = time.perf_counter_ns()
        for _ in range(n_calls):
            fn(*args)
        return (time.perf_counter_ns() - t0) / n_calls
    return Sampler(one, n_calls)


def interleaved(samplers: dict, repeats: int) -> dict:
    """Round-robin samples (one of each per round), so a slow spell of the shared machine hits
    every contender alike; returns name -> statistics."""
    got = {k: [] for k in samplers}
    for _ in range(repeats):
        for k, smp in samplers.items():
            got[k].append(smp.one())
    return {k: {**stats(v), "calls_per_sample": samplers[k].n_calls} for k, v in got.items()}


def codegen_c(f: ca.Function, folder: Path) -> Path:
    """C and header of ``f`` with the options derive-all uses (``casadi_int`` int, double)."""
    folder.mkdir(parents=True, exist_ok=True)
    cg = ca.CodeGenerator(f.name() + ".c", CODEGEN_OPTS)
    cg.add(f)
    cg.generate(str(folder) + "/")
    return folder / (f.name() + ".c")


def trig_calls(c_file: Path) -> int:
    """sin and cos calls in a generated C file (gcc merges a sin and cos of one argument into sincos)."""
    return len(re.findall(r"(?<![\w.])(?:sin|cos)\(", Path(c_file).read_text()))


# --- forward-dynamics contenders ---------------------------------------------------------------
def n_arm_params(n: int, point_mass: bool) -> int:
    return 2 * n + 1 if point_mass else 4 * n + 1


def split_params(p, n: int, point_mass: bool):
    """[m1..mn, l1..ln, (r1..rn, I1..In,) g] -> m, l, r, I, g (point mass: r = l, I = 0)."""
    m, l = [p[i] for i in range(n)], [p[n + i] for i in range(n)]
    if point_mass:
        return m, l, l, [0.0] * n, p[2 * n]
    return m, l, [p[2 * n + i] for i in range(n)], [p[3 * n + i] for i in range(n)], p[4 * n]


def casadi_recursive(n: int, point_mass: bool) -> ca.Function:
    """Articulated-body algorithm for the planar arm of SPEC §1, in CasADi SX (planar spatial algebra).

    Motion vectors are (omega_z, v_x, v_y) at the frame origin, forces (n_z, f_x, f_y). Frame i sits
    at joint i with x along link i; X_i maps motion from frame i-1 to frame i (rotation q_i, offset
    l_(i-1) along x); the link inertia is [[I + m r^2, 0, m r], [0, m, 0], [m r, 0, m]]; gravity
    enters as the base acceleration (0, 0, g). Friction is taken off tau, like the generated code.
    Same inputs and output as ``<model>_dynamics_forward``.
    """
    q, dq, tau = ca.SX.sym("q", n), ca.SX.sym("dq", n), ca.SX.sym("tau", n)
    p, pf = ca.SX.sym("p_arm", n_arm_params(n, point_mass)), ca.SX.sym("p_friction", 2 * n + 1)
    m, l, r, inertia, g = split_params(p, n, point_mass)
    X, c, IA, pA = [], [], [], []
    v_parent = ca.SX.zeros(3)
    for i in range(n):
        cq, sq = ca.cos(q[i]), ca.sin(q[i])
        px = l[i - 1] if i else 0
        Xi = ca.SX.zeros(3, 3)
        Xi[0, 0] = 1
        Xi[1, 0], Xi[1, 1], Xi[1, 2] = sq * px, cq, sq
        Xi[2, 0], Xi[2, 1], Xi[2, 2] = cq * px, -sq, cq
        v = ca.mtimes(Xi, v_parent)
        v[0] += dq[i]
        mr = m[i] * r[i]
        Ii = ca.SX.zeros(3, 3)
        Ii[0, 0], Ii[0, 2], Ii[2, 0], Ii[1, 1], Ii[2, 2] = inertia[i] + mr * r[i], mr, mr, m[i], m[i]
        hm = ca.mtimes(Ii, v)
        X.append(Xi)
        c.append(ca.vertcat(0, v[2] * dq[i], -v[1] * dq[i]))                       # v x (S dq_i)
        IA.append(Ii)
        pA.append(ca.vertcat(v[1] * hm[2] - v[2] * hm[1], -v[0] * hm[2], v[0] * hm[1]))  # v x* (I v)
        v_parent = v
    U, D, u = [None] * n, [None] * n, [None] * n
    for i in reversed(range(n)):
        U[i], D[i] = IA[i][:, 0], IA[i][0, 0]
        u[i] = tau[i] - (pf[i] * ca.tanh(dq[i] / pf[n]) + pf[n + 1 + i] * dq[i]) - pA[i][0]
        if i > 0:
            Ia = IA[i] - ca.mtimes(U[i], U[i].T) / D[i]
            pa = pA[i] + ca.mtimes(Ia, c[i]) + U[i] * u[i] / D[i]
            IA[i - 1] = IA[i - 1] + ca.mtimes([X[i].T, Ia, X[i]])
            pA[i - 1] = pA[i - 1] + ca.mtimes(X[i].T, pa)
    a_parent, ddq = ca.vertcat(0, 0, g), []
    for i in range(n):
        a = ca.mtimes(X[i], a_parent) + c[i]
        ddq.append((u[i] - ca.dot(U[i], a)) / D[i])
        a[0] += ddq[-1]
        a_parent = a
    name = f"bench_aba_{'pm' if point_mass else 'dm'}{n}"
    return ca.Function(name, [q, dq, tau, p, pf], [ca.vertcat(*ddq)],
                       ["q", "dq", "tau", "p_arm", "p_friction"], ["ddq"], {"cse": True})


@functools.cache
def _arm(n: int, point_mass: bool):
    """The derived planar arm (SymPy), once per process."""
    from ftsmc.derive.dynamics import planar_arm
    return planar_arm(n, point_mass=point_mass)


# Ablations of the generator's forward-dynamics form (ftsmc.derive.functions.forward_spec): each
# undoes one of the choices the generated code makes; "ablation_plain" undoes all three.
ABLATIONS = {"ablation_generic_solve": {"solver": "generic"},
             "ablation_relative_trig": {"trig": "relative"},
             "ablation_coriolis_product": {"coriolis": "product"},
             "ablation_plain": {"solver": "generic", "trig": "relative", "coriolis": "product"}}


def ablation(n: int, point_mass: bool, key: str) -> ca.Function:
    """The forward dynamics with the choices of ``ABLATIONS[key]`` (SymPy, imported here)."""
    from ftsmc.derive.bridge import to_casadi
    from ftsmc.derive.functions import forward_spec
    return to_casadi(forward_spec(_arm(n, point_mass), name=f"bench_{key}_{n}", **ABLATIONS[key]))


def two_link_nbg(q, dq, p):
    """The paper's 2-link point-mass arm, closed form of SPEC §1: (N11, N12, N22), B q', G."""
    m1, m2, l1, l2, g = p
    c2, s2 = np.cos(q[1]), np.sin(q[1])
    n12 = m2 * l2 * l2 + m2 * l1 * l2 * c2
    n11, n22 = (m1 + m2) * l1 * l1 + m2 * l2 * l2 + 2 * m2 * l1 * l2 * c2, m2 * l2 * l2
    k = m2 * l1 * l2 * s2
    c12 = np.cos(q[0] + q[1])
    Bdq = np.array([k * (-dq[1] * dq[0] - (dq[0] + dq[1]) * dq[1]), k * dq[0] * dq[0]])
    G = np.array([(m1 + m2) * l1 * g * np.cos(q[0]) + m2 * l2 * g * c12, m2 * l2 * g * c12])
    return (n11, n12, n22), Bdq, G


def two_link_forward(q, dq, tau, p, pf):
    """Hand-written NumPy q'' of the paper's 2-link arm (:func:`two_link_nbg`), friction, and the
    2x2 solve by its explicit inverse."""
    (n11, n12, n22), Bdq, G = two_link_nbg(q, dq, p)
    rhs = np.asarray(tau) - Bdq - G - (pf[:2] * np.tanh(dq / pf[2]) + pf[3:] * dq)
    return np.array([n22 * rhs[0] - n12 * rhs[1], n11 * rhs[1] - n12 * rhs[0]]) / (n11 * n22 - n12 * n12)


def numpy_forward(n: int, point_mass: bool, closed_form: bool = True):
    """Hand-written NumPy forward dynamics of the planar arm: :func:`two_link_forward` for the
    paper's arm (n = 2, point mass), otherwise the Jacobians of the centres of mass.

    With theta = cumsum(q) and A[i, k] the lever of link k towards the centre of mass of link i
    (l_k for k < i, r_i for k = i): J_i[:, j] = sum_(k >= j) A[i, k] (-sin theta_k, cos theta_k),
    N = sum m_i J_i^T J_i + L^T diag(I) L, bias = sum m_i J_i^T (Jdot_i q' + (0, g)), and
    q'' = solve(N, tau - bias - F).
    """
    if n == 2 and point_mass and closed_form:
        return two_link_forward
    tri = np.tril(np.ones((n, n)))
    strict = np.tril(np.ones((n, n)), -1)

    def forward(q, dq, tau, p, pf):
        p = np.asarray(p, float)
        m, l = p[:n], p[n:2 * n]
        if point_mass:
            r, g = l, p[2 * n]
        else:
            r, inertia, g = p[2 * n:3 * n], p[3 * n:4 * n], p[4 * n]
        th, om = np.cumsum(q), np.cumsum(dq)
        A = strict * l + np.diag(r)
        s, c = np.sin(th), np.cos(th)
        Jx = np.cumsum((A * -s)[:, ::-1], axis=1)[:, ::-1]
        Jy = np.cumsum((A * c)[:, ::-1], axis=1)[:, ::-1]
        mJx, mJy = m[:, None] * Jx, m[:, None] * Jy
        N = Jx.T @ mJx + Jy.T @ mJy
        if not point_mass:
            N += tri.T @ (inertia[:, None] * tri)
        w2 = om * om
        bias = mJx.T @ -(A @ (c * w2)) + mJy.T @ (g - A @ (s * w2))
        fric = pf[:n] * np.tanh(dq / pf[n]) + pf[n + 1:] * dq
        return np.linalg.solve(N, tau - bias - fric)

    return forward


def lambdify_forward(n: int, point_mass: bool):
    """SymPy ``lambdify(cse=True)`` of the derived N and right-hand side, then ``numpy.linalg.solve``."""
    import sympy as sp

    from ftsmc.derive.functions import dynamics_specs

    arm = _arm(n, point_mass)
    spec = next(s for s in dynamics_specs(arm) if s.name.endswith("_forward"))
    solve = spec.outputs[0][1]
    args = [s for port in spec.inputs for s in port.symbols]
    f = sp.lambdify(args, [solve.A, solve.b], modules="numpy", cse=True)

    def forward(q, dq, tau, p, pf):
        A, b = f(*q, *dq, *tau, *p, *pf)
        return np.linalg.solve(A, b).ravel()

    return forward


# --- Pinocchio ---------------------------------------------------------------------------------
def _cmeel_prefix() -> Path | None:
    try:
        import cmeel
        prefix = Path(cmeel.__path__[0]).parent / "cmeel.prefix"
    except ImportError:
        return None
    return prefix if (prefix / "include" / "pinocchio").is_dir() else None


class PinocchioCxx:
    """``pinocchio::aba`` compiled from the wheel's headers (header-only, g++ -O2 -DNDEBUG)."""

    impl = "C++ (pin wheel headers, header-only, g++ -O2 -DNDEBUG)"

    def __init__(self):
        prefix = _cmeel_prefix()
        if prefix is None:
            raise BuildError("the pin wheel has no headers under cmeel.prefix")
        inc = prefix / "include"
        if not (inc / "eigen3" / "Eigen").is_dir() and not Path("/usr/include/eigen3/Eigen").is_dir():
            raise BuildError("Eigen headers not found (pip install cmeel-eigen, or apt-get install libeigen3-dev)")
        cxx = os.environ.get("CXX", "g++")
        if shutil.which(cxx) is None:
            raise BuildError(f"no C++ compiler {cxx!r}")
        src = _csrc() / "bench_pinocchio.cpp"
        flags = ["-std=c++17", "-O2", "-DNDEBUG", "-fPIC", "-shared", f"-I{inc}", f"-I{inc / 'eigen3'}",
                 "-I/usr/include/eigen3", "-DBOOST_MPL_LIMIT_LIST_SIZE=30", "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30",
                 "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", "-DBOOST_FUSION_INVOKE_MAX_ARITY=12"]
        h = hashlib.sha256(json.dumps([cxx, flags, _version("pin")]).encode() + src.read_bytes())
        out = cache_dir() / f"bench-pinocchio-{h.hexdigest()[:16]}.so"
        if not out.exists():
            _say("compiling the Pinocchio harness (header-only C++, about a minute, cached) ...")
            out.parent.mkdir(parents=True, exist_ok=True)
            tmp = out.with_suffix(f".{os.getpid()}.tmp")
            proc = subprocess.run([cxx, *flags, str(src), "-o", str(tmp)], capture_output=True, text=True)
            if proc.returncode != 0:
                raise BuildError(f"compiling the Pinocchio harness failed:\n{proc.stderr[-2000:]}")
            tmp.replace(out)
        self._lib = ctypes.CDLL(str(out))
        dp = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
        self._lib.pin_build.argtypes = [ctypes.c_int, dp]
        self._lib.pin_call.argtypes = [dp] * 5
        self._lib.pin_time.argtypes = [dp] * 4 + [ctypes.c_long, ctypes.c_int, dp]
        self.n = 0

    def build(self, n: int, point_mass: bool, p_arm) -> None:
        m, l, r, inertia, g = split_params(list(p_arm), n, point_mass)
        full = np.ascontiguousarray(np.r_[m, l, r, inertia, g], float)
        self.n = self._lib.pin_build(n, full)

    def __call__(self, q, dq, tau, p, pf):
        out = np.zeros(self.n)
        c = lambda x: np.ascontiguousarray(x, float)
        self._lib.pin_call(c(q), c(dq), c(tau), c(pf), out)
        return out

    def sampler(self, inputs, sample_s: float, py_sample_s: float) -> Sampler:
        """Like :meth:`TimedC.sampler`; the model must have been built for ``inputs[3]``."""
        q, dq, tau, _, pf = (np.ascontiguousarray(x, float) for x in inputs)
        ns = np.zeros(1)
        self._lib.pin_time(q, dq, tau, pf, 2000, 1, ns)
        n_calls = max(1000, int(sample_s * 1e9 / max(ns[0], 0.1)))

        def one() -> float:
            self._lib.pin_time(q, dq, tau, pf, n_calls, 1, ns)
            return float(ns[0])
        return Sampler(one, n_calls)


class PinocchioPython:
    """``pinocchio.aba`` through its Python binding (one Python call per evaluation)."""

    impl = "Python binding (pinocchio.aba)"

    def __init__(self):
        import pinocchio
        self.pin = pinocchio

    def build(self, n: int, point_mass: bool, p_arm) -> None:
        pin = self.pin
        m, l, r, inertia, g = split_params(list(p_arm), n, point_mass)
        model, parent = pin.Model(), 0
        for i in range(n):
            placement = pin.SE3(np.eye(3), np.array([l[i - 1] if i else 0.0, 0.0, 0.0]))
            parent = model.addJoint(parent, pin.JointModelRZ(), placement, f"j{i + 1}")
            model.appendBodyToJoint(parent, pin.Inertia(m[i], np.array([r[i], 0.0, 0.0]), np.eye(3) * inertia[i]),
                                    pin.SE3.Identity())
        model.gravity.linear = np.array([0.0, -g, 0.0])
        self.model, self.data, self.n = model, model.createData(), n

    def __call__(self, q, dq, tau, p, pf):
        n = self.n
        tq = tau - (pf[:n] * np.tanh(dq / pf[n]) + pf[n + 1:] * dq)
        return np.array(self.pin.aba(self.model, self.data, q, dq, tq))

    def sampler(self, inputs, sample_s: float, py_sample_s: float) -> Sampler:
        return python_sampler(self, [np.asarray(x, float) for x in inputs], py_sample_s)


def pinocchio_backend(choice: str):
    """(backend or None, note): ``cxx`` falls back to nothing (not to Python) so figures stay comparable."""
    if choice == "off":
        return None, "not measured: disabled (--pinocchio off)"
    if _version("pin") is None:
        return None, "not measured: pin not installed (pip install pin cmeel-eigen)"
    try:
        return (PinocchioCxx() if choice in ("auto", "cxx") else PinocchioPython()), ""
    except (BuildError, OSError) as e:
        if choice == "auto":
            _say(f"Pinocchio C++ harness unavailable ({str(e).splitlines()[0]}); using the Python binding")
            try:
                return PinocchioPython(), ""
            except ImportError as e2:
                return None, f"not measured: {e2}"
        return None, f"not measured: {str(e).splitlines()[0]}"
    except ImportError as e:
        return None, f"not measured: {e}"


# --- 1. forward dynamics -----------------------------------------------------------------------
class _Skip(Exception):
    """A contender that cannot be measured here (the message says why)."""


def fd_inputs(n: int, point_mass: bool, rng: np.random.Generator):
    """A random state and a random valid parameter set of the planar arm."""
    m = rng.uniform(0.5, 2.0, n)
    l = rng.uniform(0.5, 1.5, n)
    p = np.r_[m, l, 9.81] if point_mass else np.r_[m, l, l * rng.uniform(0.2, 0.8, n), rng.uniform(0.01, 0.2, n), 9.81]
    pf = np.r_[rng.uniform(0.0, 0.5, n), rng.uniform(0.03, 0.1), rng.uniform(0.0, 0.3, n)]
    return [rng.uniform(-np.pi, np.pi, n), rng.uniform(-2, 2, n), rng.uniform(-5, 5, n), p, pf]


def _max_rel_err(ref, other, cases) -> float:
    err = 0.0
    for args in cases:
        a, b = np.ravel(ref(*args)), np.ravel(other(*args))
        err = max(err, float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(a))))))
    return err


def bench_forward(modes: _Modes, folders: dict, pin_choice: str, work: Path) -> tuple[dict, dict, dict, dict]:
    """fd_ns, fd_check (max relative error against the generated code), fd_ops (CasADi
    instruction counts of the generated C contenders) and notes."""
    fd, check, res_ops, notes = {}, {}, {}, {}
    pin, pin_note = pinocchio_backend(pin_choice)
    notes["pinocchio"] = pin.impl if pin else pin_note
    for key, n, pm in FD_MODELS:
        model = f"arm{n}{'pm' if pm else 'dm'}"
        folder = folders.get(model)
        fig, chk = {}, {}
        fd[key], check[key] = fig, chk
        if folder is None:
            fig["ftsmc"] = not_measured(f"{model} was not generated")
            continue
        _say(f"forward dynamics {model}: building and checking the contenders ...")
        c_file = Path(folder) / model / f"{model}_dynamics_forward.c"
        ours = TimedC(c_file, f"{model}_dynamics_forward", [n])
        rng = np.random.default_rng(6)
        cases = [fd_inputs(n, pm, rng) for _ in range(50)]
        timing_inputs = fd_inputs(n, pm, np.random.default_rng(2024))
        py_args = [np.asarray(x, float) for x in timing_inputs]
        ref = lambda *a: ours(*a)[0]
        c_samplers = {"ftsmc": ours.sampler(timing_inputs, modes.sample_s)}
        py_samplers = {}

        ops = res_ops.setdefault(key, {})
        ops["ftsmc"] = {"instructions": int(ca.Function.load(str(c_file.with_suffix(".casadi"))).n_instructions()),
                        "trig_calls": trig_calls(c_file)}

        def c_contender(name: str, f: ca.Function):
            src = codegen_c(f, work / "bench-src" / f.name())
            ops[name] = {"instructions": int(f.n_instructions()), "trig_calls": trig_calls(src)}
            timed = TimedC(src, f.name(), [n])
            return (lambda *a: timed(*a)[0]), (lambda: timed.sampler(timing_inputs, modes.sample_s))

        def pin_contender():
            if pin is None:
                raise _Skip(pin_note.removeprefix("not measured: "))
            call = lambda q, dq, tau, p, pf: (pin.build(n, pm, p), pin(q, dq, tau, p, pf))[1]

            def make():
                pin.build(n, pm, timing_inputs[3])
                return pin.sampler(timing_inputs, modes.sample_s, modes.py_sample_s)
            return call, make

        def py_contender(fn):
            return fn, (lambda: python_sampler(fn, py_args, modes.py_sample_s))

        contenders = {"casadi_recursive": lambda: c_contender("casadi_recursive", casadi_recursive(n, pm)),
                      **{k: (lambda k=k: c_contender(k, ablation(n, pm, k))) for k in ABLATIONS},
                      "pinocchio": pin_contender,
                      "lambdify": lambda: py_contender(lambdify_forward(n, pm)),
                      "numpy": lambda: py_contender(numpy_forward(n, pm))}
        for name, make_contender in contenders.items():
            try:
                call, make_sampler = make_contender()
                chk[name] = _max_rel_err(ref, call, cases)
                if not chk[name] <= CHECK_TOL:
                    raise _Skip(f"disagrees with the generated code (max rel. error {chk[name]:.2e})")
                python = name in ("lambdify", "numpy") or (name == "pinocchio" and not pin.impl.startswith("C++"))
                (py_samplers if python else c_samplers)[name] = make_sampler()
            except (_Skip, BuildError, ImportError, OSError, ValueError, RuntimeError) as e:
                fig[name] = not_measured(str(e).splitlines()[0])
        _say(f"forward dynamics {model}: timing {', '.join(list(c_samplers) + list(py_samplers))}")
        fig.update(interleaved(c_samplers, modes.repeats))
        fig.update(interleaved(py_samplers, modes.py_repeats))
    return fd, check, res_ops, notes


# --- 2. controller steps -----------------------------------------------------------------------
def bench_steps(modes: _Modes, scen: dict) -> dict:
    """step_ns: controller id -> {double, float} ns per call."""
    samplers = {}
    for cid in simulate.CONTROLLER_IDS:
        prob = simulate.problem(scen, cid, 1)
        x0 = simulate.initial_state(prob)
        qd, dqd, ddqd = simulate._sines_eval(*prob.ref, prob.nq, 0.0)
        inputs = [prob.q0, prob.dq0, qd, dqd, ddqd, x0, prob.p_ctrl, prob.tau_max]
        entry = function_entry(f"{CTRL_MODEL}_{cid}_step")
        sizes = [o["shape"][0] * o["shape"][1] for o in entry["outputs"]]
        for precision in ("double", "float"):
            files = entry["files"][precision]
            timed = TimedC(generated_dir() / files["c"], files["symbol"], sizes, precision)
            samplers[(cid, precision)] = timed.sampler(inputs, modes.sample_s)
    _say(f"timing {len(samplers)} controller steps ...")
    out = {}
    for (cid, precision), fig in interleaved(samplers, modes.repeats).items():
        out.setdefault(cid, {})[precision] = fig
    return out


# --- 3. closed loop ----------------------------------------------------------------------------
def numpy_loop(prob: simulate.Problem) -> np.ndarray:
    """Hand-written NumPy closed loop of SPEC §5: controller ``proposed`` (surface [40], u_r of
    [43]-[45], AFTDO [17], [28], [29], one explicit Euler step) on the 2-link point-mass arm of
    SPEC §1 (closed-form N, B, G, friction, tau_d, RK4 with the torque held). Same log as
    :func:`ftsmc.runtime.simulate.run_c` (t, q, dq, qd, tau, s, D, D_hat, k3)."""
    if prob.controller != "proposed" or prob.model != CTRL_MODEL:
        raise ValueError("numpy_loop implements controller proposed on arm2pm only")
    names = function_entry(f"{CTRL_MODEL}_proposed_step")["inputs"][6]["entries"]
    P = dict(zip(names, prob.p_ctrl))
    lam1, lam2, a, b = P["lam1"], P["lam2"], P["a"], P["b"]
    kap1, kap2, nu1, nu2 = P["kap1"], P["kap2"], P["nu1"], P["nu2"]
    k1, k2, k4, k5 = P["k1"], P["k2"], P["k4"], P["k5"]
    tau_f, beta_a, ups, rho0, rho1, rho2 = P["tau_f"], P["beta_a"], P["upsilon_a"], P["rho0"], P["rho1"], P["rho2"]
    c1, c2, k3_min, h = P["c1"], P["c2"], P["k3_min"], prob.h
    sig = lambda x, r: np.sign(x) * np.abs(x) ** r

    nominal, plant = prob.p_nom, prob.p_plant
    nq = prob.nq
    no_friction = np.zeros_like(prob.p_fric)
    no_friction[nq] = 1.0
    accel = lambda pa, q, dq, tau, friction=True: two_link_forward(q, dq, tau, pa, prob.p_fric if friction else no_friction)

    q, dq = prob.q0.copy(), prob.dq0.copy()
    z1, z2, k3, uf = dq.copy(), np.zeros(nq), np.full(nq, P["k3"]), np.zeros(nq)
    rows = []
    for k in range(prob.n_steps):
        t = k * h
        qd, dqd, ddqd = simulate._sines_eval(*prob.ref, nq, t)
        e1, e2 = q - qd, dq - dqd
        s = np.arctan(e1) + lam1 * sig(e1, a) + lam2 * sig(e2, b)
        u_eq = -sig(e2, 2 - b) * (1 / (1 + e1 * e1) + lam1 * a * np.abs(e1) ** (a - 1)) / (lam2 * b)
        u = ddqd - z2 + u_eq - kap1 * sig(s, nu1) - kap2 * sig(s, nu2)
        (n11, n12, n22), Bdq0, G0 = two_link_nbg(q, dq, nominal)
        tau = np.array([n11 * u[0] + n12 * u[1], n12 * u[0] + n22 * u[1]]) + Bdq0 + G0
        eta = dq - z1
        sg = np.sign(eta)
        delta = k3 - np.abs(uf) / beta_a - ups
        z1n = z1 + h * (u + z2 + k1 * sig(eta, 0.5) + k2 * sig(eta, 1.5))
        z2n = z2 + h * (k3 * sg + k4 * eta + k5 * eta * np.abs(eta))
        k3n = np.maximum(k3 - h * (rho0 + rho1 * np.abs(delta) ** c1 + rho2 * np.abs(delta) ** c2) * np.sign(delta), k3_min)
        ufn = uf + h * (k3 * sg - uf) / tau_f
        if not (np.all(np.isfinite(tau)) and np.all(np.isfinite(z1n))):
            raise simulate.SimulationError(f"numpy loop: not finite at t = {t:.4f} s")
        if k % prob.log_every == 0:
            td = simulate._sines_eval(*prob.dist, nq, t)[0]
            D = accel(plant, q, dq, tau + td) - accel(nominal, q, dq, tau, friction=False)
            rows.append(np.concatenate([[t], q, dq, qd, tau, s, D, z2, k3]))
        z1, z2, k3, uf = z1n, z2n, k3n, ufn

        def f(tt, qq, vv):
            return accel(plant, qq, vv, tau + simulate._sines_eval(*prob.dist, nq, tt)[0])
        k1q, k1v = dq, f(t, q, dq)
        k2q, k2v = dq + h / 2 * k1v, f(t + h / 2, q + h / 2 * k1q, dq + h / 2 * k1v)
        k3q, k3v = dq + h / 2 * k2v, f(t + h / 2, q + h / 2 * k2q, dq + h / 2 * k2v)
        k4q, k4v = dq + h * k3v, f(t + h, q + h * k3q, dq + h * k3v)
        q = q + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
        dq = dq + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    return np.array(rows)


def _python_c_loop(prob: simulate.Problem) -> np.ndarray:
    """run_python over the compiled step and forward dynamics (ctypes CFunction calls)."""
    from .build import CFunction
    step = CFunction(f"{prob.model}_{prob.controller}_step")
    fwd = CFunction(f"{prob.model}_dynamics_forward")
    return simulate.run_python(prob, step=lambda *a: [v.ravel() for v in step(*a)],
                               forward=lambda *a: fwd(*a)[0].ravel())


def _timed(fn, *args):
    t0 = time.perf_counter()
    out = fn(*args)
    return time.perf_counter() - t0, out


def bench_loop(modes: _Modes, scen: dict) -> tuple[dict, dict]:
    """loop_s: seconds for the whole 10 s horizon (the Python loops extrapolated from a shorter run
    with --quick), in rounds of C, Python-over-C and NumPy; and the largest log difference to C."""
    prob = simulate.problem(scen, "proposed", 1)
    full = prob.n_steps
    steps = full if modes.py_loop_steps is None else min(full, modes.py_loop_steps)
    short = dataclasses.replace(prob, n_steps=steps)
    runs = {"c": (simulate.run_c, prob, full), "python_c": (_python_c_loop, short, steps),
            "numpy": (numpy_loop, short, steps)}
    simulate.run_c(prob)                                     # compile / load outside the timing
    samples, logs = {k: [] for k in runs}, {}
    for r in range(max(5, modes.loop_repeats)):
        for key, (fn, pr, n) in runs.items():
            if key != "c" and r >= modes.loop_repeats:
                continue
            dt, logs[key] = _timed(fn, pr)
            samples[key].append(dt * full / n)
            if key != "c":
                _say(f"loop {key}: {dt:.2f} s for {n} samples")
    out = {k: {**stats(v), "steps_run": runs[k][2], "extrapolated": runs[k][2] != full} for k, v in samples.items()}
    check = {"steps": full}
    for key in ("python_c", "numpy"):
        rows = min(len(logs[key]), len(logs["c"]))
        check[key] = float(np.max(np.abs(logs[key][:rows, 1:] - logs["c"][:rows, 1:])))
    return out, check


def bench_compare(modes: _Modes, scen: dict) -> dict:
    """The whole comparison: 7 controllers x 5 cases through run_c, in process (libraries warm)."""
    cases = range(1, len(scen["cases"]) + 1)

    def everything():
        for cid in simulate.CONTROLLER_IDS:
            for case in cases:
                prob = simulate.problem(scen, cid, case)
                simulate.to_trajectory(prob, simulate.run_c(prob), case)

    everything()                                             # compile every loop library once
    samples = [_timed(everything)[0] for _ in range(modes.compare_repeats)]
    return {**stats(samples), "runs": len(simulate.CONTROLLER_IDS) * len(cases)}


# --- 4. derive-all -----------------------------------------------------------------------------
def _derive_cmd() -> list[str]:
    exe = Path(sys.executable).with_name("derive-all")
    if exe.exists():
        return [str(exe)]
    return [sys.executable, "-c", "import sys; from ftsmc.derive.cli import main; sys.exit(main())"]


def code_size(folder: Path) -> dict:
    cs = sorted(Path(folder).rglob("*.c"))
    fwd = [c for c in cs if c.name.endswith("_dynamics_forward.c")]
    return {"files": len(cs), "lines": sum(c.read_bytes().count(b"\n") for c in cs),
            "bytes": sum(c.stat().st_size for c in cs),
            "forward_lines": sum(c.read_bytes().count(b"\n") for c in fwd),
            "forward_bytes": sum(c.stat().st_size for c in fwd)}


def bench_derive(modes: _Modes, work: Path) -> tuple[dict, dict, dict]:
    """derive_s, code_size and the output folders (the last run of each) for the later groups."""
    times, sizes, folders = {}, {}, {}
    configs = [("default", [])] + [(f"n{n}", ["--arm", f"{n}:dm"]) for n in DERIVE_ARMS]
    for key, extra in configs:
        samples = []
        for rep in range(modes.derive_repeats):
            out = work / f"derive-{key}-{rep}"
            t0 = time.perf_counter()
            proc = subprocess.run(_derive_cmd() + extra + ["--out", str(out), "--quiet"], capture_output=True, text=True)
            samples.append(time.perf_counter() - t0)
            if proc.returncode != 0:
                raise RuntimeError(f"derive-all {' '.join(extra)} failed: {proc.stderr.strip()[-500:]}")
        times[key] = stats(samples)
        sizes[key] = code_size(out)
        for model_dir in out.iterdir():
            if model_dir.is_dir():
                folders.setdefault(model_dir.name, out)
        _say(f"derive-all {key}: {times[key]['median']:.2f} s, {sizes[key]['lines']} lines of C")
    return times, sizes, folders


# --- 5. firmware -------------------------------------------------------------------------------
def bench_firmware(modes: _Modes, enabled: bool) -> tuple[dict, str | None]:
    """(figures or {"not_measured": reason}, Markdown section or None)."""
    if not enabled:
        return not_measured("disabled (--no-firmware)"), None
    try:
        fw = importlib.import_module("ftsmc.runtime.firmware_bench")
    except ModuleNotFoundError as e:
        return not_measured(f"ftsmc.runtime.firmware_bench is not available ({e.name})"), None
    try:
        kwargs = {} if modes.firmware_samples is None else {"samples": modes.firmware_samples}
        fig = fw.firmware_figures(progress=_say, **kwargs)
        section = fw.markdown(fig) if hasattr(fw, "markdown") else None
    except Exception as e:          # a missing toolchain or a failing build: recorded, never fatal
        return not_measured(str(e).splitlines()[0] if str(e) else type(e).__name__), None
    return fig, section


# --- goals and report --------------------------------------------------------------------------
def _ratio(a, b) -> float | None:
    return a["median"] / b["median"] if measured(a) and measured(b) else None


def goals(res: dict) -> dict:
    """Each goal: the measured value, the target and met (None: not measured)."""
    fd, out = res["fd_ns"], {}

    def goal(key, value, target, better="lower", what=""):
        met = None if value is None else (value <= target if better == "lower" else value >= target)
        out[key] = {"value": value, "target": target, "met": met, "what": what}

    goal("fd_n2_vs_recursive", _ratio(fd["n2"].get("ftsmc"), fd["n2"].get("casadi_recursive")),
         GOALS["fd_n2_vs_recursive"], what="generated / CasADi ABA, n = 2 (time ratio, <= 1)")
    goal("fd_n6_vs_recursive", _ratio(fd["n6"].get("ftsmc"), fd["n6"].get("casadi_recursive")),
         GOALS["fd_n6_vs_recursive"], what="generated / CasADi ABA, n = 6 (time ratio, <= 1.2)")
    via = "" if str(res["notes"].get("pinocchio", "")).startswith("C++") else "; Python binding, not comparable"
    for key in ("n2", "n6"):
        goal(f"fd_{key}_vs_pinocchio", _ratio(fd[key].get("pinocchio"), fd[key].get("ftsmc")),
             GOALS["fd_vs_pinocchio"], "higher", f"Pinocchio / generated, n = {key[1:]} (speed-up, >= 10{via})")
    loop = res["loop_s"]
    goal("loop_c_vs_numpy", _ratio(loop.get("numpy"), loop.get("c")), GOALS["loop_c_vs_numpy"], "higher",
         "NumPy loop / C loop (speed-up, >= 200)")
    d = res["derive_s"]
    goal("derive_default_s", d["default"]["median"] if measured(d.get("default")) else None,
         GOALS["derive_default_s"], what="derive-all, default set (s, < 10)")
    goal("derive_n6_s", d["n6"]["median"] if measured(d.get("n6")) else None, GOALS["derive_n6_s"],
         what="derive-all --arm 6:dm (s, < 30)")
    return out


def _fmt(fig, unit: str = "", scale: float = 1.0, digits: int = 0) -> str:
    if not measured(fig):
        reason = fig.get("not_measured", "not measured") if isinstance(fig, dict) else "not measured"
        return f"not measured: {reason}" if not reason.startswith("not measured") else reason
    f = lambda v: f"{v * scale:,.{digits}f}"
    return f"{f(fig['median'])}{unit} ({f(fig['min'])}–{f(fig['max'])})"


_FD_ROWS = (("ftsmc", "**ftsmc generated** (`derive-all`: Lagrangian N, collected B q', G, absolute-angle trig, LDLᵀ)"),
            ("casadi_recursive", "(a) recursive baseline: ABA in CasADi SX, same codegen options"),
            ("pinocchio", "(b) Pinocchio `aba`"),
            ("lambdify", "(c) SymPy `lambdify(cse=True)` N, rhs + `numpy.linalg.solve` (Python)"),
            ("numpy", "(d) hand-written NumPy (Python; n = 2: closed form of SPEC §1, n = 6: centre-of-mass Jacobians)"),
            ("ablation_generic_solve", "ablation: generated form with CasADi's generic `solve` instead of LDLᵀ"),
            ("ablation_relative_trig", "ablation: sin/cos of the angle sums q_(j+1) + … + q_k kept"),
            ("ablation_coriolis_product", "ablation: B(q, q') q' as a matrix product"),
            ("ablation_plain", "ablation: all three (the first generator: Lagrangian N, B, G + `ca.solve`)"))


def markdown(res: dict, fw_section: str | None, old_fw_section: str | None) -> str:
    m, fd, g = res["machine"], res["fd_ns"], res["goals"]
    quick = res["quick"]
    L = ["# Benchmarks", "",
         "Written by `ftsmc bench`" + (" --quick" if quick else "") + " (`runtime/bench.py`); do not edit by hand, "
         "rerun it. Every figure is the median of repeated samples with the min–max in brackets; "
         "C is timed by `runtime/csrc/bench_harness.c` (`clock_gettime`, many calls per sample, `-O2`). "
         "The machine is shared (2 cores, other jobs running): compare figures within a table, "
         "which were measured in the same run." + (" **Quick run**: fewer repeats, Python loops "
                                                    "shortened and extrapolated." if quick else ""), "",
         "## Machine", "",
         "| what | value |", "|---|---|",
         f"| CPU | {m['cpu']} |", f"| cores | {m['cores']} |", f"| OS | {m['os']} |",
         f"| Python | {m['python']} |", f"| NumPy | {m['numpy']} |", f"| CasADi | {m['casadi']} |",
         f"| SymPy | {m['sympy']} |", f"| Pinocchio (pin) | {m['pinocchio'] or 'not installed'} |",
         f"| C compiler | {m['cc']} |", f"| C++ compiler | {m['cxx']} |", ""]
    if m.get("openblas_coretype"):
        L += [f"OPENBLAS_CORETYPE={m['openblas_coretype']} was set (left as is; it can slow NumPy's LAPACK calls).", ""]

    L += ["## Goals", "", "| goal | measured | target | met |", "|---|---:|---:|---|"]
    for key, v in g.items():
        val = "not measured" if v["value"] is None else f"{v['value']:.2f}"
        met = "not measured" if v["met"] is None else ("**met**" if v["met"] else "**not met**")
        L.append(f"| {v['what']} | {val} | {v['target']:g} | {met} |")
    missed = [v["what"].split(" (")[0] for v in g.values() if v["met"] is False]
    if missed:
        L += ["", f"Not met: {'; '.join(missed)}. Section 1 gives the figures behind each goal; "
              "`docs/benchmarks.md` says how the generated forward dynamics was chosen and what is left."]
    L.append("")

    L += ["## 1. Forward dynamics q'' = N⁻¹(τ − Bq' − G − F), ns per call", "",
          "2-link point-mass arm (`arm2pm`, as generated in `generated/`) and a 6-link arm with "
          "distributed mass (`derive-all --arm 6:dm` into a temporary folder). Friction "
          "Fc tanh(q'/vs) + Fv q' is part of every contender (Pinocchio: subtracted from τ before "
          "`aba`). Every contender was checked against the generated C on 50 random states and "
          "parameter sets before timing (max |Δ| / max(1, |q''|) in the last column).", "",
          "| implementation | n = 2 (ns) | n = 6 (ns) | n = 6 / generated | CasADi instructions n = 2 / 6 | "
          "sin+cos calls n = 2 / 6 | check n = 2 / n = 6 |",
          "|---|---:|---:|---:|---:|---:|---:|"]
    for key, label in _FD_ROWS:
        a, b = fd["n2"].get(key, not_measured("-")), fd["n6"].get(key, not_measured("-"))
        ratio = _ratio(b, fd["n6"].get("ftsmc"))
        chk = "/".join(f"{res['fd_check'][k].get(key):.0e}" if res["fd_check"][k].get(key) is not None else "–"
                       for k in ("n2", "n6"))
        ops = ["/".join(str(res["fd_ops"].get(k, {}).get(key, {}).get(what, "–")) for k in ("n2", "n6"))
               for what in ("instructions", "trig_calls")]
        ops = [o if o != "–/–" else "" for o in ops]
        ratio_s = "" if ratio is None else f"{ratio:.2f}"
        L.append(f"| {label} | {_fmt(a, digits=0)} | {_fmt(b, digits=0)} | {ratio_s} | {ops[0]} | {ops[1]} | {chk} |")
    L += ["", f"Pinocchio: {res['notes'].get('pinocchio', '')}. Python contenders: one Python call per "
          "evaluation, arguments already NumPy arrays.", ""]
    L += _fd_discussion(res)

    L += ["## 2. Controller step on the host, ns per call", "",
          "`generated/arm2pm/arm2pm_<id>_step[_f32].c`, inputs of case 1 at t = 0.", "",
          "| controller | double (ns) | float (ns) |", "|---|---:|---:|"]
    for cid, v in res["step_ns"].items():
        L.append(f"| {cid} | {_fmt(v['double'])} | {_fmt(v['float'])} |")
    L.append("")

    loop, lc = res["loop_s"], res["loop_check"]
    steps = lc["steps"]
    L += ["## 3. Closed loop (SPEC §5, 10 s at h = 2e-4, controller `proposed`, case 1)", "",
          f"{steps} samples; each: controller step, 4 plant evaluations (RK4), and every 10th sample "
          "the logged true D (2 more). Seconds for the whole horizon.", "",
          "| loop | s per 10 s run | µs per sample | vs C | max \\|Δ log\\| vs C |", "|---|---:|---:|---:|---:|"]
    for key, label in (("c", "C loop (`run_c`, `runtime/csrc/loop.c`)"),
                       ("python_c", "Python loop over the compiled C (`run_python` + ctypes `CFunction`)"),
                       ("numpy", "hand-written NumPy loop (`bench.numpy_loop`)")):
        fig = loop.get(key)
        if not measured(fig):
            L.append(f"| {label} | {_fmt(fig)} | | | |")
            continue
        ext = f" (extrapolated from {fig['steps_run']} samples)" if fig.get("extrapolated") else ""
        r = _ratio(fig, loop["c"])
        diff = "" if key == "c" else f"{lc[key]:.1e}"
        L.append(f"| {label}{ext} | {_fmt(fig, digits=3)} | {fig['median'] / steps * 1e6:.2f} | {r:.0f}x | {diff} |")
    cmp_ = res["compare_s"]
    L += ["", "The NumPy loop is the same scheme written independently (closed-form plant of SPEC §1); its "
          "log differs from the C loop's by rounding, which the switching sign(η) of the observer "
          "amplifies over the horizon. The Python loop over the compiled C gives the C loop's numbers "
          "exactly.", "", f"Whole comparison (7 controllers × 5 cases, `run_c`, in process, libraries already built): "
          f"{_fmt(cmp_, ' s', digits=3)}.", ""]

    L += ["## 4. `derive-all` (SymPy derivation + CasADi C) and code size", "",
          "Wall time of the `derive-all` process (start-up included) into a temporary folder; C is "
          "every generated `.c` file (double and float).", "",
          "| arms | wall time (s) | C files | C lines | C bytes | forward-dynamics C lines |",
          "|---|---:|---:|---:|---:|---:|"]
    for key, fig in res["derive_s"].items():
        cs = res["code_size"].get(key, {})
        label = "default set (arm2pm + 7 controllers, arm3dm)" if key == "default" else f"`--arm {key[1:]}:dm`"
        L.append(f"| {label} | {_fmt(fig, digits=2)} | {cs.get('files', '')} | {cs.get('lines', 0):,} | "
                 f"{cs.get('bytes', 0):,} | {cs.get('forward_lines', 0):,} |")
    L.append("")

    if fw_section:
        L += [fw_section.rstrip(), ""]
    else:
        reason = res["firmware"].get("not_measured", "") if isinstance(res["firmware"], dict) else ""
        L += ["## Firmware (Cortex-M4F, QEMU mps2-an386)", ""]
        if old_fw_section:
            body = old_fw_section.split("\n", 1)[1].strip()
            L += [f"Not re-measured in this run ({reason}); the figures below are from an earlier "
                  "`firmware_figures()` run.", "", body, ""]
        else:
            L += [f"not measured: {reason}", ""]
    return "\n".join(L).rstrip() + "\n"


def _fd_discussion(res: dict) -> list[str]:
    fd, g, ops = res["fd_ns"], res["goals"], res.get("fd_ops", {})
    lines = ["What the figures say:", ""]
    r2, r6 = g["fd_n2_vs_recursive"]["value"], g["fd_n6_vs_recursive"]["value"]
    trig = lambda k, name: ops.get(k, {}).get(name, {}).get("trig_calls", "?")
    if r2 is not None:
        a, b = fd["n2"]["ftsmc"], fd["n2"]["casadi_recursive"]
        tie = (" Their min–max ranges overlap: at n = 2 the two are a tie within this machine's noise, "
               "and the verdict of the goal can flip from run to run." if a["min"] <= b["max"] and b["min"] <= a["max"] else "")
        lines.append(f"- n = 2: the generated code takes {r2:.2f}× the time of the recursive CasADi ABA "
                     f"({trig('n2', 'ftsmc')} sin/cos calls of 3 different angles against "
                     f"{trig('n2', 'casadi_recursive')} of 2, which gcc pairs into `sincos`).{tie}")
    if r6 is not None:
        lines.append(f"- n = 6: {r6:.2f}× the ABA, with {trig('n6', 'ftsmc')} sin/cos calls "
                     f"(the recursion: {trig('n6', 'casadi_recursive')}).")
    for key, label in (("ablation_generic_solve", "CasADi's generic solve (QR) instead of LDLᵀ"),
                       ("ablation_relative_trig", "sin/cos of relative angle sums"),
                       ("ablation_coriolis_product", "B q' as a matrix product"),
                       ("ablation_plain", "all three, the plain Lagrangian form")):
        r = _ratio(fd["n6"].get(key), fd["n6"].get("ftsmc"))
        if r is not None:
            lines.append(f"- Ablation, n = 6, {label}: {r:.2f}× the generated code "
                         f"({trig('n6', key)} sin/cos calls).")
    lines += ["- The ablations rebuild the forward dynamics with `ftsmc.derive.functions.forward_spec` "
              "undoing one choice of the generator at a time; they are how the generated form was chosen.", ""]
    return lines


def run_all(quick: bool = False, pinocchio: str = "auto", firmware: bool = True) -> tuple[dict, str | None]:
    """Every figure (the ``--json`` document) and the firmware Markdown section, if measured."""
    modes = _Modes(quick)
    compiler()
    scen = scenario_mod.load()
    res = {"quick": quick, "machine": machine()}
    with tempfile.TemporaryDirectory(prefix="ftsmc-bench-") as tmp:
        work = Path(tmp)
        res["derive_s"], res["code_size"], folders = bench_derive(modes, work)
        folders[CTRL_MODEL] = generated_dir()                 # n = 2: the committed generated code
        res["fd_ns"], res["fd_check"], res["fd_ops"], res["notes"] = bench_forward(modes, folders, pinocchio, work)
    res["step_ns"] = bench_steps(modes, scen)
    res["loop_s"], res["loop_check"] = bench_loop(modes, scen)
    res["compare_s"] = bench_compare(modes, scen)
    res["firmware"], fw_section = bench_firmware(modes, firmware)
    res["goals"] = goals(res)
    return res, fw_section


def _old_firmware_section(path: Path) -> str | None:
    if not path.exists():
        return None
    m = re.search(r"^## Firmware \(Cortex-M4F, QEMU mps2-an386\)\n.*?(?=^## |\Z)", path.read_text(), re.S | re.M)
    if not m:
        return None
    head, _, body = m.group(0).partition("\n")
    body = body.strip()
    if body.startswith("not measured:"):
        return None
    if body.startswith("Not re-measured"):            # kept from an earlier run already
        body = body.split("\n\n", 1)[1] if "\n\n" in body else ""
    return f"{head}\n\n{body}\n" if body else None


def register(subparsers) -> None:
    p = subparsers.add_parser("bench", help="benchmarks against peers, written into BENCHMARKS.md",
                              description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true",
                   help="fewer repeats; Python loops shortened to 500 samples and extrapolated")
    p.add_argument("--json", action="store_true", help="print every figure as JSON on stdout")
    p.add_argument("--md", type=Path, default=Path("BENCHMARKS.md"), help="Markdown file to (re)write")
    p.add_argument("--no-md", action="store_true", help="do not write the Markdown file")
    p.add_argument("--pinocchio", choices=("auto", "cxx", "python", "off"), default="auto",
                   help="Pinocchio contender: C++ harness (auto falls back to the Python binding), Python, off")
    p.add_argument("--no-firmware", action="store_true", help="skip the firmware figures")
    p.set_defaults(run=run)


def run(args) -> int:
    res, fw_section = run_all(args.quick, args.pinocchio, not args.no_firmware)
    if not args.no_md:
        text = markdown(res, fw_section, _old_firmware_section(args.md))
        args.md.write_text(text)
        _say(f"wrote {args.md}")
    if args.json:
        print(json.dumps(res, indent=1, sort_keys=True))
    else:
        for key, v in res["goals"].items():
            met = "not measured" if v["met"] is None else ("met" if v["met"] else "NOT met")
            val = "-" if v["value"] is None else f"{v['value']:.2f}"
            print(f"{v['what']}: {val} -> {met}")
    return 0
