"""The physical world of a PIL run, on the host: the plant, and what the drive reads and applies.

What the drive reads and what the plant gets is runtime.sensing.World, the very object the host
loops (``simulate.run_python``, the MuJoCo plant) use: the encoder (``sense``), the delay and the
torque resolution (``actuate``), the actuator's lag state (``lag``, ``applied``). The velocity
filter is not run here: the firmware estimates q' itself (SPEC §13) and returns its estimate.
The plant is the generated one (the simulate C loop's own ``plant_period`` of runtime/csrc/loop.c:
plant.substeps RK4 steps, the lag integrated with it) or MuJoCo (runtime.mujoco_plant.Driven,
the class ``--plant mujoco`` simulates with). Per period::

    qm = world.sense(k, plant.q)                  # sent to the firmware (and plant.dq if it reads q')
    applied, D = plant.period(k, tau_cmd)         # tau_cmd: the firmware's saturated command
"""
from __future__ import annotations

import ctypes

import numpy as np

from ..problem import Problem, SimulationError
from ..sensing import World
from ..simulate import _loop_lib


def _dp():
    return np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")


class GeneratedPlant:
    """RK4 of the generated forward dynamics with the scenario's true parameters, friction and
    disturbance, under ``world``'s actuator (the simulate C loop's functions)."""

    engine = "generated"

    def __init__(self, prob: Problem, world: World):
        lib = _loop_lib(prob.robot, prob.controller)
        i, d, dp = ctypes.c_int, ctypes.c_double, _dp()
        lib.ftsmc_reference.argtypes = [i, d, i, dp, dp, dp, dp]
        lib.ftsmc_lumped.argtypes = [i, d, dp, dp, dp, dp, dp, dp, dp, i, dp, dp]
        lib.ftsmc_plant_period.argtypes = [i, d, i, dp, dp, dp, dp, dp, i, dp, ctypes.c_void_p, d, d]
        lib.ftsmc_lumped.restype = lib.ftsmc_plant_period.restype = i
        self.lib, self.prob, self.world = lib, prob, world
        self.q, self.dq = prob.q0.copy(), prob.dq0.copy()
        self._ref = (prob.ref[0], np.ascontiguousarray(prob.ref[1]))
        self._dist = (prob.dist[0], np.ascontiguousarray(prob.dist[1]))
        self._p = [np.ascontiguousarray(a) for a in (prob.p_nom, prob.p_plant, prob.p_fric)]

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def reference(self, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """qd, qd', qd'' at t = k h, as the simulate C loop has them: a file reference's table row,
        else the sines (the loop's own ``sines``)."""
        n = self.prob.nq
        if self.prob.ref_table is not None:
            row = self.prob.ref_table[k]
            return row[:n].copy(), row[n:2 * n].copy(), row[2 * n:].copy()
        qd, dqd, ddqd = np.zeros(n), np.zeros(n), np.zeros(n)
        self.lib.ftsmc_reference(k, self.prob.h, self._ref[0], self._ref[1], qd, dqd, ddqd)
        return qd, dqd, ddqd

    def period(self, k: int, tau_cmd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The command of sample k through the actuator, the plant over [t_k, t_k+1); returns the
        torque the plant feels at t_k and D = q''_true(applied) - q''_nominal(tau_cmd) there."""
        world, h = self.world, self.prob.h
        tau_cmd = np.ascontiguousarray(tau_cmd, float)
        u = np.ascontiguousarray(world.actuate(tau_cmd), float)
        applied = np.ascontiguousarray(world.applied(u), float).copy()
        p_nom, p_plant, p_fric = self._p
        D = np.zeros(self.prob.nq)
        if self.lib.ftsmc_lumped(k, h, self.q, self.dq, applied, tau_cmd, p_nom, p_plant, p_fric,
                                 self._dist[0], self._dist[1], D):
            raise SimulationError(f"plant: forward dynamics failed at t = {k * h:.4f} s", k * h)
        lag = world.lag
        ta, e_half, e_full = (None, 1.0, 1.0) if lag is None else (lag.tau_a.ctypes.data, lag.e_half, lag.e_full)
        if self.lib.ftsmc_plant_period(k, h, world.drive.substeps, self.q, self.dq, u, p_plant, p_fric,
                                       self._dist[0], self._dist[1], ta, e_half, e_full) \
                or not np.all(np.isfinite(self.dq)):
            raise SimulationError(f"plant: state not finite at t = {(k + 1) * h:.4f} s", k * h)
        return applied, D

    def entries(self) -> dict:
        return self.prob.plant_entries()


class MujocoPlant(GeneratedPlant):
    """MuJoCo as the true plant (runtime.mujoco_plant.Driven: its model, friction and disturbance
    through the passive-force callback, the lag at each stage); reference as the generated plant."""

    engine = "mujoco"

    def __init__(self, prob: Problem, world: World):
        if not prob.robot.is_urdf:
            raise ValueError(f"--plant mujoco needs a URDF robot (model {prob.model} is planar; try --robot ur5)")
        super().__init__(prob, world)
        from ..mujoco_plant import Driven
        self.driven = Driven(prob, world)
        self.q, self.dq = self.driven.state(0)

    def __enter__(self):
        self.driven.__enter__()
        return self

    def __exit__(self, *exc):
        return self.driven.__exit__(*exc)

    def period(self, k: int, tau_cmd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        tau_cmd = np.asarray(tau_cmd, float)
        applied, D = self.driven.period(k, self.world.actuate(tau_cmd), tau_cmd, True)
        self.q, self.dq = self.driven.state(k + 1)
        return applied, D

    def entries(self) -> dict:
        return self.driven.entries()


PLANTS = {"generated": GeneratedPlant, "mujoco": MujocoPlant}
