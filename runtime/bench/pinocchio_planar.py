"""Pinocchio's ``aba`` for the planar arm: C++ from the ``pin`` wheel's headers
(``csrc/bench_pinocchio.cpp``, built once and cached) or the Python binding."""
from __future__ import annotations

import ctypes
import hashlib
import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np

from ..build import BuildError, cache_dir
from .harness import Sampler, csrc, python_sampler, say
from .machine import version
from .planar import split_params


def _cmeel_prefix() -> Path | None:
    try:
        import cmeel
        prefix = Path(cmeel.__path__[0]).parent / "cmeel.prefix"
    except ImportError:
        return None
    return prefix if (prefix / "include" / "pinocchio").is_dir() else None


def _casadi_flags() -> tuple[list[str], list[str]]:
    """Compile and link flags for CasADi's C++ API from the casadi wheel (headers and libcasadi)."""
    import casadi
    root = Path(casadi.__file__).parent
    if not (root / "include" / "casadi" / "casadi.hpp").is_file() or not list(root.glob("libcasadi.so*")):
        raise BuildError("the casadi wheel has no C++ headers or libcasadi.so")
    return [f"-I{root / 'include'}"], [f"-L{root}", "-lcasadi", f"-Wl,-rpath,{root}"]


def build_pinocchio_harness(name: str, casadi: bool = False) -> Path:
    """``csrc/<name>`` compiled against the pin wheel's headers (g++ -O2 -DNDEBUG) into a cached
    shared library, linked with the wheel's libpinocchio_default where it has one (its compiled
    aba, rnea and their derivatives; else header-only, minutes the first time); ``casadi``: an executable
    linked with the casadi wheel's libcasadi, Pinocchio on ``casadi::SX`` (-O0: it only builds
    expressions; its algorithms are instantiated for the joints of a serial chain only: about a
    minute the first time)."""
    prefix = _cmeel_prefix()
    if prefix is None:
        raise BuildError("the pin wheel has no headers under cmeel.prefix")
    inc = prefix / "include"
    if not (inc / "eigen3" / "Eigen").is_dir() and not Path("/usr/include/eigen3/Eigen").is_dir():
        raise BuildError("Eigen headers not found (pip install cmeel-eigen, or apt-get install libeigen3-dev)")
    cxx = os.environ.get("CXX", "g++")
    if shutil.which(cxx) is None:
        raise BuildError(f"no C++ compiler {cxx!r}")
    src = csrc() / name
    kind = ["-O0", "-DNDEBUG"] if casadi else ["-O2", "-DNDEBUG", "-fPIC", "-shared"]
    flags = ["-std=c++17", *kind, f"-I{inc}", f"-I{inc / 'eigen3'}",
             "-I/usr/include/eigen3", "-DBOOST_MPL_LIMIT_LIST_SIZE=30", "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30",
             "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", "-DBOOST_FUSION_INVOKE_MAX_ARITY=12"]
    link = []
    if not casadi and (prefix / "lib" / "libpinocchio_default.so").is_file():
        # the wheel's own compiled algorithms (its explicit instantiations for double): the harness
        # calls them instead of instantiating every joint type again (seconds, not minutes, to build)
        flags.append("-DPINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION")
        link = [f"-L{prefix / 'lib'}", "-lpinocchio_default", f"-Wl,-rpath,{prefix / 'lib'}"]
    if casadi:
        cflags, link = _casadi_flags()
        flags += cflags
    key = [cxx, flags, version("pin")] + ([link, version("casadi")] if casadi else [])
    h = hashlib.sha256(json.dumps(key).encode() + src.read_bytes())
    out = cache_dir() / f"{src.stem.replace('_', '-')}-{h.hexdigest()[:16]}{'' if casadi else '.so'}"
    if not out.exists():
        say(f"compiling {name} (Pinocchio C++ from the wheel's headers, minutes, cached) ...")
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = out.with_suffix(f".{os.getpid()}.tmp")
        proc = subprocess.run([cxx, *flags, str(src), "-o", str(tmp), *link], capture_output=True, text=True)
        if proc.returncode != 0:
            raise BuildError(f"compiling {name} failed:\n{proc.stderr[-2000:]}")
        tmp.replace(out)
    return out


def cxx_impl() -> str:
    """What the C++ contender is, as the bench reports it."""
    prefix = _cmeel_prefix()
    if prefix is not None and (prefix / "lib" / "libpinocchio_default.so").is_file():
        return "C++ (the pin wheel's compiled libpinocchio_default; harness g++ -O2 -DNDEBUG)"
    return "C++ (pin wheel headers, header-only, g++ -O2 -DNDEBUG)"


class PinocchioCxx:
    """``pinocchio::aba`` of the pin wheel (its compiled library, or its headers), called from C++."""

    impl = property(lambda self: cxx_impl())

    def __init__(self):
        out = build_pinocchio_harness("bench_pinocchio.cpp")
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
    if version("pin") is None:
        return None, "not measured: pin not installed (pip install pin cmeel-eigen)"
    try:
        return (PinocchioCxx() if choice in ("auto", "cxx") else PinocchioPython()), ""
    except (BuildError, OSError) as e:
        if choice == "auto":
            say(f"Pinocchio C++ harness unavailable ({str(e).splitlines()[0]}); using the Python binding")
            try:
                return PinocchioPython(), ""
            except ImportError as e2:
                return None, f"not measured: {e2}"
        return None, f"not measured: {str(e).splitlines()[0]}"
    except ImportError as e:
        return None, f"not measured: {e}"

