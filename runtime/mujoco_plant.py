"""``--plant mujoco``: the true plant simulated by MuJoCo, an engine ftsmc did not write.

MuJoCo loads the model's URDF (generated/<m>/<m>.urdf) with visuals and collisions stripped and
locked joints made fixed (fixed links are fused into their moving body, as derive/robots merges
them); contacts, joint limits and every constraint are off, MuJoCo's own damping, armature,
friction loss and stiffness are zero. The true plant's 10 inertial entries per body (SPEC §8:
m, m·c, inertia about the body origin) are converted to MuJoCo's mass, centre of mass and principal
inertia about it, and written into the compiled model. MuJoCo integrates with its RK4 at h with
tau held (``qfrc_applied``); friction Fc tanh(q'/vs) + Fv q' and the disturbance tau_d(t) enter
through the passive-force callback, which MuJoCo's RK4 calls at every stage with that stage's
velocity and time (t, t + h/2, t + h/2, t + h: the stage times of the generated plant's RK4).
The controller is the generated C step, called through ctypes (runtime.build.CFunction).
A drive's sensing and actuation (SPEC §13) are runtime.sensing's models, as the generated plant's:
plant.substeps RK4 steps of h / substeps per period, and the actuator's lag state, solved exactly
with the command held, added through the same callback at each stage's time.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

from .problem import Problem, SimulationError, initial_state, k3_index, no_friction, reference_at, sines_eval
from .robot import INERTIAL, Robot

INSTALL = "--plant mujoco needs MuJoCo: install ftsmc[mujoco] (pip install 'ftsmc[mujoco]')"


def require():
    """The mujoco module, or a ValueError saying in one line how to install it."""
    try:
        import mujoco
    except ImportError:
        raise ValueError(INSTALL) from None
    return mujoco


def urdf_text(robot: Robot) -> str:
    """The robot's URDF for MuJoCo: no visual/collision/transmission elements, locked joints fixed,
    no mimic tags, and compiler options (fuse fixed links, keep the file's inertia)."""
    entry = robot.entry
    root = ET.fromstring(robot.urdf().read_text())
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for el in link.findall(tag):
                link.remove(el)
    for tag in ("transmission", "gazebo"):
        for el in root.findall(tag):
            root.remove(el)
    locked = entry.get("locked", {})
    for joint in root.iter("joint"):
        name = joint.get("name")
        if name in locked:
            if locked[name] != 0.0:
                raise ValueError(f"--plant mujoco: locked joint {name} at {locked[name]} (only 0 is supported)")
            joint.set("type", "fixed")
            for tag in ("mimic", "limit", "axis", "dynamics"):
                for el in joint.findall(tag):
                    joint.remove(el)
    mj = ET.SubElement(root, "mujoco")
    ET.SubElement(mj, "compiler", {"fusestatic": "true", "discardvisual": "true", "balanceinertia": "true",
                                   "angle": "radian"})
    return ET.tostring(root, encoding="unicode")


def to_mujoco(v) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """10 entries (m, m c, I about the origin) -> (mass, com, principal moments, quat w x y z of the axes)."""
    m, c = float(v[0]), np.asarray(v[1:4], float) / float(v[0])
    I0 = np.array([[v[4], v[5], v[7]], [v[5], v[6], v[8]], [v[7], v[8], v[9]]], float)
    Ic = I0 - m * (c @ c * np.eye(3) - np.outer(c, c))              # parallel axis theorem
    lam, R = np.linalg.eigh(Ic)
    if np.linalg.det(R) < 0:
        R[:, 0] = -R[:, 0]
    return m, c, lam, _quat(R)


def from_mujoco(m: float, c, lam, quat) -> list[float]:
    """The inverse of :func:`to_mujoco` (for plant.json: what MuJoCo simulated, in SPEC §8 entries)."""
    R = _rot(np.asarray(quat, float))
    c = np.asarray(c, float)
    I0 = R @ np.diag(lam) @ R.T + m * (c @ c * np.eye(3) - np.outer(c, c))
    return [m, *(m * c), I0[0, 0], I0[0, 1], I0[1, 1], I0[0, 2], I0[1, 2], I0[2, 2]]


def _quat(R: np.ndarray) -> np.ndarray:
    import mujoco
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R).ravel())
    return q


def _rot(q: np.ndarray) -> np.ndarray:
    import mujoco
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, q / np.linalg.norm(q))
    return R.reshape(3, 3)


class Plant:
    """The compiled MuJoCo model of ``robot`` with the true plant's parameters written in."""

    def __init__(self, robot: Robot, p_plant: np.ndarray, h: float):
        """``h``: MuJoCo's time step (the control period over the plant's substeps)."""
        mujoco = require()
        self.mujoco, entry = mujoco, robot.entry
        self.model = model = robot.name
        arm = robot.entries("dynamics_forward", "p_arm")
        try:
            m = mujoco.MjModel.from_xml_string(urdf_text(robot))
        except ValueError as e:
            raise ValueError(f"--plant mujoco: MuJoCo cannot load {entry['urdf']}: {e}") from None
        self.bodies = robot.bodies()
        self.body_ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in self.bodies]
        jids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in entry["joints"]]
        if min(self.body_ids + jids) < 0 or m.nv != entry["n"]:
            raise ValueError(f"--plant mujoco: MuJoCo's model of {model} has {m.nv} dofs and bodies "
                             f"{[m.body(i).name for i in range(m.nbody)]}; expected the chain {self.bodies}")
        self.qadr = np.array([m.jnt_qposadr[j] for j in jids])
        self.vadr = np.array([m.jnt_dofadr[j] for j in jids])
        values = dict(zip(arm, p_plant))
        for b, bid in zip(self.bodies, self.body_ids):
            mass, com, lam, quat = to_mujoco([values[f"{b}.{k}"] for k in INERTIAL])
            m.body_mass[bid], m.body_ipos[bid], m.body_inertia[bid], m.body_iquat[bid] = mass, com, lam, quat
        m.opt.gravity[:] = values["g"] * np.asarray(entry["gravity"], float)
        m.opt.timestep = h
        m.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT) | int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
        m.jnt_limited[:] = 0
        m.jnt_stiffness[:] = 0.0
        for field in ("dof_damping", "dof_armature", "dof_frictionloss"):
            getattr(m, field)[:] = 0.0
        self.m, self.d = m, mujoco.MjData(m)
        mujoco.mj_setConst(m, self.d)

    def entries(self) -> dict[str, float]:
        """SPEC §8 name -> value of what MuJoCo simulates (converted back from its model)."""
        m, out = self.m, {}
        for b, bid in zip(self.bodies, self.body_ids):
            v = from_mujoco(float(m.body_mass[bid]), m.body_ipos[bid], m.body_inertia[bid], m.body_iquat[bid])
            out.update({f"{b}.{k}": float(x) for k, x in zip(INERTIAL, v)})
        out["g"] = float(-m.opt.gravity[2])
        return out


class Driven:
    """MuJoCo as the true plant of one run, one control period at a time, under ``world``'s
    actuator (runtime.sensing.World: delay and resolution already in the torque ``u`` it is
    given; the lag added at each RK4 stage through the passive-force callback). Used by
    :func:`run` and by ``ftsmc pil`` (runtime/pil/world.py): one implementation of the world.
    A context manager: the callback is installed on entry and the previous one restored on exit."""

    engine = "mujoco"

    def __init__(self, prob: Problem, world):
        self.mj = require()
        robot, nq = prob.robot, prob.nq
        self.prob, self.world = prob, world
        self.sub, self.lag = world.drive.substeps, world.lag
        self.plant = Plant(robot, prob.p_plant, prob.h / self.sub)
        self.fwd = robot.cfunction("dynamics_forward")
        self.fric = robot.entries("dynamics_forward", "p_friction")
        pf = dict(zip(self.fric, prob.p_fric))
        Fc = np.array([pf[f"Fc.{j}"] for j in robot.joints])
        Fv = np.array([pf[f"Fv.{j}"] for j in robot.joints])
        vs, vadr, lag = pf["vs"], self.plant.vadr, self.lag
        self.zero_f = no_friction(robot)
        self.held = held = {"u": np.zeros(nq), "t0": 0.0}   # the command and the start of the plant step (lag)

        def passive(model, data):      # at every RK4 stage: tau_d(t) - F(q') (+ the lag's torque) of that stage
            v = data.qvel[vadr]
            data.qfrc_passive[vadr] += sines_eval(*prob.dist, nq, data.time)[0] - (Fc * np.tanh(v / vs) + Fv * v)
            if lag is not None:
                u = held["u"]
                data.qfrc_passive[vadr] += u + (lag.tau_a - u) * np.exp(-lag.w * (data.time - held["t0"]))
        self._passive = passive
        d = self.plant.d
        d.qpos[self.plant.qadr], d.qvel[vadr] = prob.q0, prob.dq0

    def __enter__(self):
        self._old = self.mj.get_mjcb_passive()
        self.mj.set_mjcb_passive(self._passive)
        return self

    def __exit__(self, *exc):
        self.mj.set_mjcb_passive(self._old)
        return False

    def state(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """(q, q') at t_k (MuJoCo's clock set to t_k)."""
        d, p = self.plant.d, self.plant
        d.time = k * self.prob.h
        return d.qpos[p.qadr].copy(), d.qvel[p.vadr].copy()

    def period(self, k: int, u: np.ndarray, tau_cmd: np.ndarray, log: bool):
        """Advance over [t_k, t_k+1) with ``u`` held; when ``log``, (applied torque at t_k, D at t_k)."""
        mj, m, d, p, lag, held = self.mj, self.plant.m, self.plant.d, self.plant, self.lag, self.held
        t = k * self.prob.h
        q, dq = d.qpos[p.qadr].copy(), d.qvel[p.vadr].copy()
        held["u"], held["t0"] = u, t
        d.qfrc_applied[p.vadr] = 0.0 if lag is not None else u
        out = None
        for j in range(self.sub):
            if j == 0 and log:
                applied = self.world.applied(u).copy()
                mj.mj_forward(m, d)                              # true q'' at (t, q, q', applied)
                out = applied, d.qacc[p.vadr] - np.ravel(self.fwd(q, dq, tau_cmd, self.prob.p_nom, self.zero_f)[0])
                mj.mj_RungeKutta(m, d, 4)                        # mj_step without its mj_forward again
            else:
                mj.mj_step(m, d)
            if lag is not None:
                lag.advance(u)
                held["t0"] = d.time
        if not np.all(np.isfinite(d.qvel)):
            raise SimulationError(f"{self.prob.controller}: MuJoCo state not finite at t = {t:.4f} s", t)
        return out

    def entries(self) -> dict[str, float]:
        out = self.plant.entries()
        out.update({n: float(v) for n, v in zip(self.fric, self.prob.p_fric)})
        return out


def run(prob: Problem, backend: str = "auto") -> tuple[np.ndarray, dict]:
    """The closed loop of SPEC §5 with MuJoCo as the plant; returns (log as simulate.run_c, plant
    entries). ``backend`` is the generated plant's option (the step is always the generated C)."""
    world = prob.world()
    nq, h = prob.nq, prob.h
    step = prob.robot.cfunction(f"{prob.controller}_step")
    k3i = k3_index(prob)
    x = initial_state(prob)
    rows = []
    with Driven(prob, world) as plant:
        for k in range(prob.n_steps):
            t = k * h
            q, dq = plant.state(k)
            qd, dqd, ddqd = reference_at(prob, k)
            qm, dqm = world.read(k, q, dq)
            tau, xn, s, dhat, tau_raw = (np.ravel(v) for v in step(qm, dqm, qd, dqd, ddqd, x, prob.p_ctrl, prob.tau_max))
            if not (np.all(np.isfinite(tau)) and np.all(np.isfinite(xn))) or np.any(np.isnan(tau_raw)):
                raise SimulationError(f"{prob.controller}: torque or state not finite at t = {t:.4f} s", t)
            out = plant.period(k, world.actuate(tau), tau, k % prob.log_every == 0)
            if out is not None:
                applied, D = out
                rows.append(np.concatenate([[t], q, dq, qd, applied, s, D, dhat]
                                           + ([x[k3i:k3i + nq]] if k3i >= 0 else []) + [qm, dqm, tau]))
            x = xn
    return np.array(rows), plant.entries()
