"""Sensing and actuation of a drive (SPEC §13): the scenario's [sensing], [actuator] and
plant.substeps as one typed :class:`Drive`, and the physical world's models as plain functions.

Every entry is off by default (:data:`IDEAL`): the loop of SPEC §5 (exact q and q', torque at
once, one RK4 step per period) is then run with exactly the floating-point operations it had
before these entries existed. The models below are what runtime/csrc/loop.c does, operation for
operation (``run_python`` and the MuJoCo plant use them; so can a processor-in-the-loop host, which
applies the same world to an emulated firmware):

- :func:`encoder`: q~ = D * rint((q + noise) / D), D = 2 pi / counts (1 / counts for a prismatic
  joint); rint rounds half to even (C's nearbyint in the default rounding mode).
- :class:`VelocityFilter`: v_k = v_(k-1) + alpha ((q~_k - q~_(k-1)) / h - v_(k-1)),
  alpha = 1 - exp(-2 pi f_c h), v_0 = q'(0). The controller's side (the firmware's, in PIL).
- :class:`DelayLine`: the command of sample k applied from sample k + d (0 before).
- :func:`quantise`: Dtau * rint(tau / Dtau) of the saturated command.
- :class:`Lag`: tau_a' = 2 pi f_a (u - tau_a), integrated exactly over each plant step with u
  held: tau_a(t0 + c dt) = u + (tau_a(t0) - u) exp(-2 pi f_a c dt), at the RK4 stage times.
- :func:`plant_period`: the plant over one period: ``substeps`` RK4 steps of h / substeps.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .values import ScenarioError, keys, number

SENSING_KEYS = ("preset", "counts", "noise", "velocity", "cutoff_hz", "delay", "seed")
ACTUATOR_KEYS = ("resolution", "bandwidth_hz")
VELOCITIES = ("exact", "difference")
PRESETS = ("drive",)
MAX_COUNTS = 2**40          # counts per revolution (a 40-bit encoder is beyond any product)
MAX_DELAY = 10_000          # samples
MAX_SUBSTEPS = 1000


@dataclass(frozen=True)
class Sensing:
    """What the controller reads (SPEC §13): per-joint encoder counts (0: exact) and noise (rad or
    m, standard deviation), the velocity ("exact" or "difference" with ``cutoff_hz``), the delay in
    samples, the noise generator's seed, and the preset the values came from (or None)."""

    counts: tuple[int, ...]
    noise: tuple[float, ...]
    velocity: str = "exact"
    cutoff_hz: float | None = None
    delay: int = 0
    seed: int = 0
    preset: str | None = None


@dataclass(frozen=True)
class Actuator:
    """What the plant gets: torque resolution per joint (N m or N; 0: exact) and the current
    loop's bandwidth (Hz; None: infinite)."""

    resolution: tuple[float, ...]
    bandwidth_hz: float | None = None


@dataclass(frozen=True)
class Drive:
    """Sensing, actuator and plant substeps of one scenario (``h`` its control period)."""

    sensing: Sensing
    actuator: Actuator
    substeps: int
    h: float
    prismatic: tuple[bool, ...]

    @property
    def ideal(self) -> bool:
        """Every entry off: the loop of SPEC §5."""
        s, a = self.sensing, self.actuator
        return (not any(s.counts) and not any(s.noise) and s.velocity == "exact" and s.delay == 0
                and not any(a.resolution) and a.bandwidth_hz is None and self.substeps == 1)

    @property
    def reads_velocity(self) -> bool:
        """The controller reads q' (exact); False: it estimates q' from q~ by difference."""
        return self.sensing.velocity == "exact"

    @property
    def alpha(self) -> float:
        """The velocity filter's gain 1 - exp(-2 pi f_c h) (0 when velocity is exact)."""
        fc = self.sensing.cutoff_hz
        return 0.0 if fc is None else -math.expm1(-2.0 * math.pi * fc * self.h)

    def steps(self) -> np.ndarray:
        """Encoder step per joint (rad or m; 0: exact)."""
        return np.array([0.0 if c == 0 else (1.0 if p else 2.0 * math.pi) / c
                         for c, p in zip(self.sensing.counts, self.prismatic)])

    def lag(self) -> "Lag | None":
        return None if self.actuator.bandwidth_hz is None else Lag(self.actuator.bandwidth_hz, self.h / self.substeps)

    def noise(self, case: int, n_steps: int) -> np.ndarray | None:
        """The encoder noise of every sample (n_steps x n), from a generator seeded by (seed, case)
        as SPEC §10 seeds a campaign's samples; None without noise."""
        sigma = np.asarray(self.sensing.noise, float)
        if not np.any(sigma):
            return None
        rng = np.random.default_rng(np.random.SeedSequence([self.sensing.seed, case]))
        return rng.standard_normal((n_steps, len(sigma))) * sigma

    def packed(self) -> np.ndarray:
        """The C loop's world vector: [difference, alpha, delay, substeps, noise, e_half, e_full,
        lag, encoder steps (n), torque resolution (n)] (see loop.c)."""
        lag = self.lag()
        e_half, e_full = (lag.e_half, lag.e_full) if lag else (1.0, 1.0)
        head = [float(not self.reads_velocity), self.alpha, float(self.sensing.delay), float(self.substeps),
                float(any(self.sensing.noise)), e_half, e_full, float(lag is not None)]
        return np.concatenate([head, self.steps(), np.asarray(self.actuator.resolution, float)])

    def describe(self) -> dict:
        """The entries as a record says which sensing a result assumed (JSON-ready)."""
        s, a = self.sensing, self.actuator
        return {"ideal": self.ideal, "preset": s.preset, "counts": list(s.counts), "noise": list(s.noise),
                "velocity": s.velocity, "cutoff_hz": s.cutoff_hz, "delay": s.delay, "seed": s.seed,
                "resolution": list(a.resolution), "bandwidth_hz": a.bandwidth_hz, "substeps": self.substeps}


def text(d: dict) -> str:
    """One line for a :meth:`Drive.describe` record (reports)."""
    if d["ideal"]:
        return "exact sensing, torque at once"
    vel = "exact velocity" if d["velocity"] == "exact" else f"velocity by difference at {d['cutoff_hz']:g} Hz"
    bw = "infinite bandwidth" if d["bandwidth_hz"] is None else f"bandwidth {d['bandwidth_hz']:g} Hz"
    pre = f"preset {d['preset']}: " if d["preset"] else ""
    return (f"{pre}counts {sorted(set(d['counts']))}, noise {sorted(set(d['noise']))}, {vel}, delay {d['delay']}, "
            f"torque resolution {[float(f'{r:.3g}') for r in d['resolution']]}, {bw}, substeps {d['substeps']}")


def ideal(n: int, h: float, prismatic=None) -> Drive:
    """Every entry off (SPEC §5's loop)."""
    return Drive(Sensing((0,) * n, (0.0,) * n), Actuator((0.0,) * n), 1, h, tuple(prismatic or (False,) * n))


# ----------------------------------------------------------------------------------- parsing
def _per_joint(value, where: str, n: int, integer: bool = False) -> tuple:
    """A number for every joint, or a list of n; each >= 0 (integers for counts)."""
    items = value if isinstance(value, list) else [value] * n
    if isinstance(value, list) and len(value) != n:
        raise ScenarioError(f"{where} must be a number or a list of {n} (one per joint; got {value!r})")
    out = []
    for i, v in enumerate(items):
        w = f"{where}[{i}]" if isinstance(value, list) else where
        if integer:
            if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= MAX_COUNTS:
                raise ScenarioError(f"{w} must be an integer in 0..2^40 (0: exact; got {v!r})")
            out.append(int(v))
        else:
            out.append(number(v, w, 0.0, strict=False))
    return tuple(out)


def _integer(value, where: str, low: int, high: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ScenarioError(f"{where} must be an integer in {low}..{high} (got {value!r})")
    return int(value)


def parse(raw: dict, n: int, h: float, tau_max, prismatic) -> Drive:
    """The [sensing] and [actuator] tables and plant.substeps of the TOML data ``raw``, checked
    (each error one line naming the entry); ``preset = "drive"`` fills what is not given."""
    sens, act = raw.get("sensing", {}), raw.get("actuator", {})
    for name, tbl, known in (("sensing", sens, SENSING_KEYS), ("actuator", act, ACTUATOR_KEYS)):
        if not isinstance(tbl, dict):
            raise ScenarioError(f"[{name}] must be a table")
        keys(tbl, known, name)
    plant = raw.get("plant", {})
    substeps = _integer(plant.get("substeps", 1), "plant.substeps", 1, MAX_SUBSTEPS)
    preset = sens.get("preset")
    if preset is not None and preset not in PRESETS:
        raise ScenarioError(f"sensing.preset must be one of {', '.join(PRESETS)} (got {preset!r})")
    sens, act = (_drive_defaults(sens, act, h, tau_max) if preset == "drive" else (sens, act))
    velocity = sens.get("velocity", "exact")
    if velocity not in VELOCITIES:
        raise ScenarioError(f"sensing.velocity must be exact or difference (got {velocity!r})")
    cutoff = sens.get("cutoff_hz")
    if velocity == "difference":
        if cutoff is None:
            raise ScenarioError("sensing.cutoff_hz is not set (velocity = difference needs the filter's cutoff, Hz)")
        cutoff = number(cutoff, "sensing.cutoff_hz", 0.0)
        if not cutoff < 0.5 / h:
            raise ScenarioError(f"sensing.cutoff_hz = {cutoff:g} must be below the Nyquist frequency "
                                f"1 / (2 h) = {0.5 / h:g} Hz")
    elif cutoff is not None:
        raise ScenarioError("sensing.cutoff_hz is set but sensing.velocity is exact (set velocity = difference)")
    delay = _integer(sens.get("delay", 0), "sensing.delay", 0, MAX_DELAY)
    seed = _integer(sens.get("seed", 0), "sensing.seed", 0, 2**63 - 1)
    bandwidth = act.get("bandwidth_hz")
    if bandwidth is not None:
        bandwidth = number(bandwidth, "actuator.bandwidth_hz", 0.0)
    resolution = _per_joint(act.get("resolution", 0.0), "actuator.resolution", n)
    for i, (r, lim) in enumerate(zip(resolution, tau_max)):
        if r and not r < lim:
            raise ScenarioError(f"actuator.resolution[{i}] = {r:g} must be below limits.tau_max[{i}] = {lim:g}")
    return Drive(Sensing(_per_joint(sens.get("counts", 0), "sensing.counts", n, integer=True),
                         _per_joint(sens.get("noise", 0.0), "sensing.noise", n), velocity, cutoff, delay, seed, preset),
                 Actuator(resolution, bandwidth), substeps, h, tuple(prismatic))


def _drive_defaults(sens: dict, act: dict, h: float, tau_max) -> tuple[dict, dict]:
    """SPEC §13's drive: 2^17 counts, no noise, velocity by difference at 0.1 / h, delay 1,
    torque resolution 1e-3 tau_max, bandwidth 0.2 / h; what the scenario gives wins."""
    if "resolution" not in act and not all(math.isfinite(v) for v in tau_max):
        raise ScenarioError("sensing.preset = drive sets the torque resolution to 1e-3 limits.tau_max, but "
                            "limits.tau_max is not set on every joint; set it, or actuator.resolution")
    s = {"counts": 2**17, "noise": 0.0, "velocity": "difference", "delay": 1, **sens}
    if s["velocity"] == "difference":
        s.setdefault("cutoff_hz", 0.1 / h)
    a = {"bandwidth_hz": 0.2 / h, **act}
    a.setdefault("resolution", [1e-3 * v for v in tau_max])
    return s, a


def prismatic(robot) -> tuple[bool, ...]:
    """Per joint, whether it is prismatic (its encoder counts per metre); planar arms: none."""
    chain = robot.entry.get("chain") or [{}] * robot.n
    return tuple(j.get("type") == "prismatic" for j in chain)


# ----------------------------------------------------------------------------------- the world
def encoder(q: np.ndarray, steps: np.ndarray, noise: np.ndarray | None = None) -> np.ndarray:
    """q~ of one sample: noise added, then rounded to the encoder's steps (0: exact)."""
    x = q if noise is None else q + noise
    return np.where(steps > 0, steps * np.rint(x / np.where(steps > 0, steps, 1.0)), x)


def quantise(tau: np.ndarray, resolution: np.ndarray) -> np.ndarray:
    """The torque rounded to the actuator's resolution (0: exact)."""
    return np.where(resolution > 0, resolution * np.rint(tau / np.where(resolution > 0, resolution, 1.0)), tau)


class VelocityFilter:
    """The controller's velocity by difference of q~ (first-order low pass); ``v`` starts at the
    q'(0) given to init, and the first sample returns it unchanged."""

    def __init__(self, alpha: float, h: float, dq0):
        self.alpha, self.h = alpha, h
        self.v = np.array(dq0, float)
        self.q_prev = None

    def __call__(self, qm: np.ndarray) -> np.ndarray:
        if self.q_prev is not None:
            self.v = self.v + self.alpha * ((qm - self.q_prev) / self.h - self.v)
        self.q_prev = qm.copy()
        return self.v


class DelayLine:
    """The command of sample k comes out at sample k + d; zeros before."""

    def __init__(self, d: int, n: int):
        self.buf = np.zeros((max(d, 1), n))
        self.d, self.k = d, 0

    def __call__(self, tau: np.ndarray) -> np.ndarray:
        if self.d == 0:
            return tau
        j = self.k % self.d
        out = self.buf[j].copy()
        self.buf[j] = tau
        self.k += 1
        return out


class Lag:
    """The current loop's first-order lag as a plant state (``tau_a``, 0 at t = 0), solved exactly
    over each plant step of ``dt`` with the command held."""

    def __init__(self, bandwidth_hz: float, dt: float):
        w = 2.0 * math.pi * bandwidth_hz
        self.w = w
        self.e_half, self.e_full = math.exp(-w * 0.5 * dt), math.exp(-w * dt)
        self.tau_a = None

    def stage(self, u: np.ndarray, s: int) -> np.ndarray:
        """tau_a at RK4 stage ``s`` (0: start, 1 and 2: middle, 3: end) of the current step."""
        e = (1.0, self.e_half, self.e_half, self.e_full)[s]
        return self.tau_a if s == 0 else u + (self.tau_a - u) * e

    def advance(self, u: np.ndarray) -> None:
        self.tau_a = u + (self.tau_a - u) * self.e_full


def plant_period(q, dq, u, t: float, k: int, h: float, substeps: int, accel, lag: Lag | None = None):
    """(q, q') after one control period [t, t + h) (t = k h): ``substeps`` RK4 steps of h / substeps
    with ``u`` held (through ``lag`` if given). ``accel(time, q, q', tau)`` is the plant's q''
    with the disturbance at ``time`` added to tau. Stage times as loop.c's: the period's end is
    (k + 1) h."""
    hs = h / substeps
    for j in range(substeps):
        ts = t if j == 0 else t + j * hs
        te = (k + 1) * h if j + 1 == substeps else t + (j + 1) * hs
        times = (ts, ts + hs / 2, ts + hs / 2, te)
        tau = (lambda s: u) if lag is None else (lambda s: lag.stage(u, s))
        k1q, k1v = dq, accel(times[0], q, dq, tau(0))
        k2q, k2v = dq + hs / 2 * k1v, accel(times[1], q + hs / 2 * k1q, dq + hs / 2 * k1v, tau(1))
        k3q, k3v = dq + hs / 2 * k2v, accel(times[2], q + hs / 2 * k2q, dq + hs / 2 * k2v, tau(2))
        k4q, k4v = dq + hs * k3v, accel(times[3], q + hs * k3q, dq + hs * k3v, tau(3))
        q = q + hs / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
        dq = dq + hs / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        if lag is not None:
            lag.advance(u)
    return q, dq


class World:
    """The physical world of one run around a controller: :meth:`read` gives what the step takes
    (q~ and, exact or estimated, q'), :meth:`actuate` turns the step's saturated torque into what
    the plant gets over the period, :meth:`applied` is the torque the plant feels at the period's
    start (the lag's state, or the held command). One period, as loop.c runs it::

        world = prob.world()                       # or World(scen.world, dq0, drive.noise(case, n_steps))
        qm, dqm = world.read(k, q, dq)             # PIL: world.sense(k, q); the firmware estimates dq
        tau = <the controller's step>(qm, dqm, ...)   # saturated
        u = world.actuate(tau)                     # delayed, quantised
        logged = world.applied(u).copy()           # what the plant feels at t_k
        q, dq = plant_period(q, dq, u, k * h, k, h, drive.substeps, accel, world.lag)
    """

    def __init__(self, drive: Drive, dq0, noise: np.ndarray | None = None):
        self.drive, self.noise = drive, noise
        self.steps = drive.steps()
        self.resolution = np.asarray(drive.actuator.resolution, float)
        self.filter = None if drive.reads_velocity else VelocityFilter(drive.alpha, drive.h, dq0)
        self.delay = DelayLine(drive.sensing.delay, len(self.steps))
        self.lag = drive.lag()
        if self.lag is not None:
            self.lag.tau_a = np.zeros(len(self.steps))

    def sense(self, k: int, q) -> np.ndarray:
        """The encoder's reading at sample k (the host's side in PIL)."""
        return encoder(q, self.steps, None if self.noise is None else self.noise[k])

    def read(self, k: int, q, dq) -> tuple[np.ndarray, np.ndarray]:
        qm = self.sense(k, q)
        return qm, (dq if self.filter is None else self.filter(qm))

    def actuate(self, tau) -> np.ndarray:
        return quantise(self.delay(tau), self.resolution)

    def applied(self, u) -> np.ndarray:
        return u if self.lag is None else self.lag.tau_a
