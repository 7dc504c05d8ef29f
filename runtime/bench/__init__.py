"""``ftsmc bench``: the generated C against its peers, recorded in BENCHMARKS.md (issue #6).

Groups of figures, each a median with its min–max over repeats (a benchmark, not a test: it
never fails because the machine is slow), one module per thing measured:

1. :mod:`.forward` — forward dynamics per call, in C and in Python, for the 2-link point-mass
   arm and a 6-link distributed-mass arm: the generated code against the contenders of
   :mod:`.planar` (recursive CasADi SX ABA, the generator's ablations, SymPy ``lambdify``,
   hand-written NumPy) and Pinocchio's ``aba`` (:mod:`.pinocchio_planar`, C++ from the ``pin``
   wheel's headers); every contender is checked against the generated code before it is timed;
2. :mod:`.steps` — the controller step per call, double and float, for every controller id;
3. :mod:`.loop` — the closed loop of SPEC §5 in C, in Python over the compiled functions and in
   hand NumPy, and the whole comparison (7 controllers x 5 cases);
4. :mod:`.derive_all` — ``derive-all`` wall time and generated code size;
5. :mod:`.firmware` — the firmware figures (Cortex-M4F under QEMU), when its tools exist;
6. :mod:`.robots` — forward and inverse dynamics of the URDF robots (UR5, Panda): the generated
   C against a recursive ABA / RNEA in CasADi SX from the manifest's chain (:mod:`.spatial`) and
   Pinocchio's C++ ``aba`` / ``rnea`` (:mod:`.pinocchio_chain`), and ``derive-all --urdf``; with
   the issue-19 contenders of :mod:`.peers`: the baked forward and Pinocchio's ``aba`` on CasADi SX
   (:mod:`.pinocchio_casadi`);
7. :mod:`.derivatives` — q'' and dq''/d(q, q', tau), dtau/d(q, q', a) of the URDF robots: the generated
   ``dforward``/``dinverse`` (and baked) against Pinocchio's C++ and SX derivatives;
8. :mod:`.growth` — SX instruction counts of the forward dynamics on random chains of 2 to 16 joints;
9. :mod:`.operations` — per generated function of the URDF robots, operations by kind and ``.text`` size;
10. :mod:`.knee` — ns per operation against ``.text`` size and where it jumps (the instruction-cache
    knee); the robot groups also measure the KUKA iiwa made from pybullet's URDF (:mod:`.iiwa`), and
    :mod:`.report_limit` writes section 10 and the goals of issue 26.

Shared: :mod:`.harness` (run modes, statistics, the C timing harness ``csrc/bench_harness.c``,
``clock_gettime``, many calls per sample, ``-O2``; the agreement check), :mod:`.machine`,
:mod:`.report` (goals and BENCHMARKS.md; the robots' part in :mod:`.report_robots`, issue 19's in
:mod:`.report_peers`), :mod:`.cli` (``ftsmc bench``: register/run).
SymPy is imported only inside the functions that need it (lambdify, the ablations), so
``import ftsmc.runtime.bench`` keeps the runtime free of SymPy.
"""
from __future__ import annotations

from . import machine, pinocchio_chain, report, robots, spatial
from .cli import register, run, run_all
from .forward import fd_inputs
from .harness import CHECK_TOL, measured, max_rel_err, not_measured, stats
from .loop import numpy_loop
from .pinocchio_planar import PinocchioCxx, PinocchioPython, pinocchio_backend
from .planar import ABLATIONS, ablation, casadi_recursive, lambdify_forward, numpy_forward, two_link_forward

__all__ = ["machine", "pinocchio_chain", "report", "robots", "spatial", "ABLATIONS", "CHECK_TOL", "PinocchioCxx", "PinocchioPython", "ablation", "casadi_recursive",
           "fd_inputs", "lambdify_forward", "max_rel_err", "measured", "not_measured", "numpy_forward",
           "numpy_loop", "pinocchio_backend", "register", "run", "run_all", "stats", "two_link_forward"]
