"""Pinocchio's C++ ``aba`` and ``rnea`` and their derivatives (``computeABADerivatives``,
``computeRNEADerivatives``) for a serial chain given as the manifest's plain data
(``csrc/bench_pinocchio_chain.cpp``, linked with the wheel's compiled algorithms, built once and
cached)."""
from __future__ import annotations

import ctypes

import numpy as np

from .harness import Sampler
from .pinocchio_planar import build_pinocchio_harness, cxx_impl

_TYPES = {"revolute": 0, "prismatic": 1}


def _c(x) -> np.ndarray:
    return np.ascontiguousarray(np.asarray(x, float).ravel())


class PinocchioChain:
    """One chain built in Pinocchio (C++): forward (friction off tau, then ``aba``) and ``rnea``."""

    impl = property(lambda self: cxx_impl())

    def __init__(self, chain: list[dict], gravity, p_arm, friction_index=None):
        """``friction_index``: positions of (Fc_1..Fc_n, vs, Fv_1..Fv_n) in p_friction (default: that order)."""
        lib = ctypes.CDLL(str(build_pinocchio_harness("bench_pinocchio_chain.cpp")))
        dp = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
        ip = np.ctypeslib.ndpointer(dtype=np.int32, flags="C_CONTIGUOUS")
        lib.pinc_build.restype = ctypes.c_void_p
        lib.pinc_build.argtypes = [ctypes.c_int, ip] + [dp] * 5
        lib.pinc_free.argtypes = [ctypes.c_void_p]
        lib.pinc_aba.argtypes = [ctypes.c_void_p] + [dp] * 5
        lib.pinc_rnea.argtypes = [ctypes.c_void_p] + [dp] * 4
        lib.pinc_aba_derivatives.argtypes = [ctypes.c_void_p] + [dp] * 8
        lib.pinc_rnea_derivatives.argtypes = [ctypes.c_void_p] + [dp] * 6
        lib.pinc_time.argtypes = [ctypes.c_void_p, ctypes.c_int] + [dp] * 4 + [ctypes.c_long, ctypes.c_int, dp]
        self._lib, self.n = lib, len(chain)
        types = np.array([_TYPES[j["type"]] for j in chain], np.int32)
        self._h = lib.pinc_build(self.n, types, _c([j["R"] for j in chain]), _c([j["p"] for j in chain]),
                                 _c([j["axis"] for j in chain]), _c(p_arm), _c(gravity))
        if not self._h:
            raise ValueError("Pinocchio harness refused the chain")
        n = self.n
        self._fi = np.arange(2 * n + 1) if friction_index is None else np.asarray(friction_index)

    def __del__(self):
        if getattr(self, "_h", None):
            self._lib.pinc_free(self._h)

    def _pf(self, pf) -> np.ndarray:
        return _c(np.asarray(pf, float)[self._fi])

    def forward(self, q, dq, tau, pf) -> np.ndarray:
        out = np.zeros(self.n)
        self._lib.pinc_aba(self._h, _c(q), _c(dq), _c(tau), self._pf(pf), out)
        return out

    def inverse(self, q, dq, a) -> np.ndarray:
        out = np.zeros(self.n)
        self._lib.pinc_rnea(self._h, _c(q), _c(dq), _c(a), out)
        return out

    def dforward(self, q, dq, tau, pf) -> list[np.ndarray]:
        """q'', dq''/dq, dq''/dq', dq''/dtau (friction included, as the generated dforward)."""
        n = self.n
        out = [np.zeros(n)] + [np.zeros((n, n)) for _ in range(3)]
        self._lib.pinc_aba_derivatives(self._h, _c(q), _c(dq), _c(tau), self._pf(pf), *out)
        return out

    def dinverse(self, q, dq, a) -> list[np.ndarray]:
        """dtau/dq, dtau/dq', dtau/da."""
        out = [np.zeros((self.n, self.n)) for _ in range(3)]
        self._lib.pinc_rnea_derivatives(self._h, _c(q), _c(dq), _c(a), *out)
        return out

    def sampler(self, which: str, inputs, sample_s: float) -> Sampler:
        """ns per call of ``forward`` or ``dforward`` (inputs q, dq, tau, p_friction), ``inverse``
        or ``dinverse`` (q, dq, a)."""
        kind = {"forward": 0, "inverse": 1, "dforward": 2, "dinverse": 3}[which]
        q, dq, x = (_c(v) for v in inputs[:3])
        pf = self._pf(inputs[3]) if kind in (0, 2) else np.zeros(1)
        ns = np.zeros(1)
        self._lib.pinc_time(self._h, kind, q, dq, x, pf, 2000, 1, ns)
        n_calls = max(1000, int(sample_s * 1e9 / max(ns[0], 0.1)))
        keep = (q, dq, x, pf)

        def one() -> float:
            keep  # the arrays live as long as the sampler
            self._lib.pinc_time(self._h, kind, q, dq, x, pf, n_calls, 1, ns)
            return float(ns[0])
        return Sampler(one, n_calls)
