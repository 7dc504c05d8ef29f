"""The physical world of a PIL run, on the host: the plant, and what the drive reads and applies.

The plant is the generated one (RK4 of the generated forward dynamics, the very C of the
simulate loop, runtime/csrc/loop.c, one period per call) or MuJoCo. Between plant and firmware
sits the sensing seam (SPEC §13): :class:`Exact` reads q and q' as they are and applies the
command as it is; a drive's encoder, delay and actuator models replace it with the same two
methods.
"""
from __future__ import annotations

import ctypes

import numpy as np

from ..problem import Problem, SimulationError, no_friction, sines_eval
from ..simulate import _loop_lib


class Exact:
    """Exact sensing and actuation (SPEC §5): the drive reads (q, q'), the plant gets tau_cmd."""

    reads_velocity = True

    def read(self, k: int, q: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """What the drive reads at sample k: (q̃, ṽ); ṽ is None when the firmware estimates q'."""
        return q.copy(), dq.copy()

    def apply(self, k: int, tau_cmd: np.ndarray) -> np.ndarray:
        """The torque the plant gets over [t_k, t_k+1) for the command of sample k."""
        return tau_cmd


def _dp():
    return np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")


class GeneratedPlant:
    """RK4 of the generated forward dynamics with the scenario's true parameters, friction and
    disturbance, tau held over the period (the simulate C loop's own functions)."""

    engine = "generated"

    def __init__(self, prob: Problem):
        lib = _loop_lib(prob.robot, prob.controller)
        i, d, dp = ctypes.c_int, ctypes.c_double, _dp()
        lib.ftsmc_reference.argtypes = [i, d, i, dp, dp, dp, dp]
        lib.ftsmc_lumped.argtypes = [i, d, dp, dp, dp, dp, dp, dp, i, dp, dp]
        lib.ftsmc_plant_period.argtypes = [i, d, dp, dp, dp, dp, dp, i, dp]
        lib.ftsmc_lumped.restype = lib.ftsmc_plant_period.restype = i
        self.lib, self.prob = lib, prob
        self.q, self.dq = prob.q0.copy(), prob.dq0.copy()
        self._ref = (prob.ref[0], np.ascontiguousarray(prob.ref[1]))
        self._dist = (prob.dist[0], np.ascontiguousarray(prob.dist[1]))
        self._p = [np.ascontiguousarray(a) for a in (prob.p_nom, prob.p_plant, prob.p_fric)]

    def reference(self, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        n = self.prob.nq
        qd, dqd, ddqd = np.zeros(n), np.zeros(n), np.zeros(n)
        self.lib.ftsmc_reference(k, self.prob.h, self._ref[0], self._ref[1], qd, dqd, ddqd)
        return qd, dqd, ddqd

    def lumped(self, k: int, tau: np.ndarray) -> np.ndarray:
        """D = q''_true - q''_nominal at the current state (the log's D)."""
        D = np.zeros(self.prob.nq)
        p_nom, p_plant, p_fric = self._p
        if self.lib.ftsmc_lumped(k, self.prob.h, self.q, self.dq, np.ascontiguousarray(tau), p_nom, p_plant, p_fric,
                                 self._dist[0], self._dist[1], D):
            raise SimulationError(f"plant: forward dynamics failed at t = {k * self.prob.h:.4f} s", k * self.prob.h)
        return D

    def advance(self, k: int, tau: np.ndarray) -> None:
        _, p_plant, p_fric = self._p
        if self.lib.ftsmc_plant_period(k, self.prob.h, self.q, self.dq, np.ascontiguousarray(tau), p_plant, p_fric,
                                       self._dist[0], self._dist[1]) or not np.all(np.isfinite(self.dq)):
            raise SimulationError(f"plant: state not finite at t = {(k + 1) * self.prob.h:.4f} s", k * self.prob.h)

    def entries(self) -> dict:
        return self.prob.plant_entries()


class MujocoPlant(GeneratedPlant):
    """MuJoCo as the true plant (runtime.mujoco_plant's model, friction and disturbance through
    its passive-force callback, RK4 at h); reference and the nominal model as the generated plant."""

    engine = "mujoco"

    def __init__(self, prob: Problem):
        super().__init__(prob)
        from .. import mujoco_plant
        if not prob.robot.is_urdf:
            raise ValueError(f"--plant mujoco needs a URDF robot (model {prob.model} is planar; try --robot ur5)")
        self.mj = mujoco_plant.require()
        self.plant = mujoco_plant.Plant(prob.robot, prob.p_plant, prob.h)
        robot, nq = prob.robot, prob.nq
        pf = dict(zip(robot.entries("dynamics_forward", "p_friction"), prob.p_fric))
        Fc = np.array([pf[f"Fc.{j}"] for j in robot.joints])
        Fv = np.array([pf[f"Fv.{j}"] for j in robot.joints])
        vadr, vs = self.plant.vadr, pf["vs"]

        def passive(model, data):
            v = data.qvel[vadr]
            data.qfrc_passive[vadr] += sines_eval(*prob.dist, nq, data.time)[0] - (Fc * np.tanh(v / vs) + Fv * v)
        self._passive = passive
        self._fwd, self._zero_f = robot.cfunction("dynamics_forward"), no_friction(robot)
        d = self.plant.d
        d.qpos[self.plant.qadr], d.qvel[vadr] = prob.q0, prob.dq0

    def _sync(self):
        d, p = self.plant.d, self.plant
        self.q, self.dq = d.qpos[p.qadr].copy(), d.qvel[p.vadr].copy()

    def lumped(self, k: int, tau: np.ndarray) -> np.ndarray:
        """D = q''_true (MuJoCo, at t_k with friction and tau_d) - q''_nominal (generated, no friction)."""
        mj, m, d, p = self.mj, self.plant.m, self.plant.d, self.plant
        old = mj.get_mjcb_passive()
        mj.set_mjcb_passive(self._passive)
        try:
            d.time, d.qfrc_applied[p.vadr] = k * self.prob.h, tau
            mj.mj_forward(m, d)
            true = d.qacc[p.vadr].copy()
        finally:
            mj.set_mjcb_passive(old)
        return true - np.ravel(self._fwd(self.q, self.dq, tau, self.prob.p_nom, self._zero_f)[0])

    def advance(self, k: int, tau: np.ndarray) -> None:
        mj, m, d = self.mj, self.plant.m, self.plant.d
        old = mj.get_mjcb_passive()
        mj.set_mjcb_passive(self._passive)
        try:
            d.time, d.qfrc_applied[self.plant.vadr] = k * self.prob.h, tau
            mj.mj_step(m, d)
        finally:
            mj.set_mjcb_passive(old)
        self._sync()
        if not np.all(np.isfinite(self.dq)):
            raise SimulationError(f"plant: MuJoCo state not finite at t = {(k + 1) * self.prob.h:.4f} s", k * self.prob.h)

    def entries(self) -> dict:
        out = self.plant.entries()
        out.update({n: float(v) for n, v in zip(self.prob.robot.entries("dynamics_forward", "p_friction"), self.prob.p_fric)})
        return out


PLANTS = {"generated": GeneratedPlant, "mujoco": MujocoPlant}
