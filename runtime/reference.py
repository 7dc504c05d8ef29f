"""A reference from the user's task (issue 25): ``[reference] samples = "FILE.csv"`` or
``[reference] waypoints = "FILE.csv"`` instead of the sums of sines.

- **samples**: columns ``t`` and every joint name (any order, any rate, t from 0, increasing); a
  C² cubic spline (SciPy's not-a-knot CubicSpline) through them gives qd, qd', qd''.
- **waypoints**: every joint name, one row per waypoint; a time-optimal jerk-limited trajectory
  (ruckig) from each waypoint to the next, at rest at each, all joints synchronised, within the
  URDF's velocity limits (or ``reference.velocity``, lower) and ``reference.acceleration`` and
  ``reference.jerk`` (stated by the user; required). Waypoint k is reached at ``times[k]``; the
  last is held for ``reference.hold`` seconds (default 0) before the reference ends.

Either is evaluated once per control period into a table (qd, qd', qd'' at t_k = k h, the times
the C loop computes) that every closed loop reads instead of the sines. Every check is made when a
scenario is parsed (one line naming the parameter): a missing, extra or duplicated column, a value
that is not a finite number, times that do not increase, a waypoint outside the joint limits, a
velocity over a URDF limit, a horizon beyond the trajectory's end, a file whose ``reference.sha256``
does not match.
"""
from __future__ import annotations

import csv
import functools
import hashlib
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .values import ScenarioError

FILE_KEYS = ("samples", "waypoints")
MOTION_KEYS = ("velocity", "acceleration", "jerk", "hold")      # waypoints only
KEYS = FILE_KEYS + ("sha256",) + MOTION_KEYS
INSTALL = "reference.waypoints needs ruckig: pip install 'ftsmc[reference]'"
MAX_TABLE_BYTES = 2**30        # one reference table in memory (as simulate.MAX_LOG_BYTES for a log)
VELOCITY_TOL = 1e-9            # relative: a trajectory at its limit is not over it


@dataclass(frozen=True, eq=False)
class Sampled:
    """A reference from a file (made by :func:`build`; cached per file version and limits, so the
    many parses of a campaign or a tuning share one object and its tables)."""

    kind: str                                  # "samples" | "waypoints"
    path: str
    sha256: str
    joints: tuple[str, ...]
    times: tuple[float, ...]                   # the samples' t, or when each waypoint is reached
    points: tuple[tuple[float, ...], ...]      # one row per sample / waypoint, joint order
    limits: tuple | None = None                # waypoints: (velocity, acceleration, jerk) per joint
    hold: float = 0.0                          # waypoints: the last one held this long

    @property
    def n(self) -> int:
        return len(self.joints)

    @property
    def end(self) -> float:
        return self.times[-1] + self.hold

    def evaluate(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """qd, qd', qd'' at the times ``t`` (each len(t) x n)."""
        t = np.atleast_1d(np.asarray(t, float))
        if self.kind == "samples":
            sp = _spline(self)
            return sp(t), sp(t, 1), sp(t, 2)
        segs, starts = _segments(self), np.asarray(self.times[:-1])
        idx = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(segs) - 1)
        out = np.empty((3, len(t), self.n))
        for r, (k, tk) in enumerate(zip(idx, t)):
            local = min(max(tk - starts[k], 0.0), segs[k].duration)
            out[:, r] = segs[k].at_time(local)
        return out[0], out[1], out[2]

    def start(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """qd, qd', qd'' at t = 0."""
        return tuple(v[0] for v in self.evaluate([0.0]))

    def at0(self) -> tuple[np.ndarray, np.ndarray]:
        """Value and velocity at t = 0 (as Sines.at0)."""
        q, dq, _ = self.start()
        return q, dq

    def table(self, h: float, n_steps: int) -> np.ndarray:
        """(n_steps, 3 n): qd, qd', qd'' at t_k = k h (k * h as the C loop computes it)."""
        return _table(self, float(h), int(n_steps))


@functools.lru_cache(maxsize=8)
def _spline(ref: Sampled):
    from scipy.interpolate import CubicSpline
    return CubicSpline(np.asarray(ref.times), np.asarray(ref.points), axis=0)


@functools.lru_cache(maxsize=8)
def _segments(ref: Sampled) -> list:
    return [seg for seg, _ in _ruckig(ref.points, ref.limits)]


@functools.lru_cache(maxsize=4)
def _table(ref: Sampled, h: float, n_steps: int) -> np.ndarray:
    t = np.arange(n_steps) * h
    out = np.ascontiguousarray(np.hstack(ref.evaluate(t)))
    out.setflags(write=False)
    return out


def require_ruckig():
    try:
        import ruckig
    except ImportError:
        raise ScenarioError(INSTALL) from None
    return ruckig


def _ruckig(points, limits) -> list:
    """(trajectory, duration) from each waypoint to the next, rest to rest, every joint synchronised."""
    ruckig = require_ruckig()
    n = len(points[0])
    vel, acc, jerk = limits
    out = []
    for a, b in zip(points[:-1], points[1:]):
        inp = ruckig.InputParameter(n)
        inp.current_position, inp.target_position = list(a), list(b)
        inp.current_velocity = inp.current_acceleration = inp.target_velocity = inp.target_acceleration = [0.0] * n
        inp.max_velocity, inp.max_acceleration, inp.max_jerk = list(vel), list(acc), list(jerk)
        traj = ruckig.Trajectory(n)
        result = ruckig.Ruckig(n).calculate(inp, traj)
        if result != ruckig.Result.Working and result != ruckig.Result.Finished:
            raise ScenarioError(f"reference.waypoints: ruckig found no trajectory from {list(a)} to {list(b)} ({result})")
        out.append((traj, float(traj.duration)))
    return out


# ------------------------------------------------------------------------------ reading the file
def _read_csv(path: Path, key: str, columns: tuple[str, ...]) -> np.ndarray:
    """The file's rows as an array in ``columns`` order; every problem one line naming ``key``."""
    where = f"reference.{key} = {str(path)!r}"
    try:
        with open(path, newline="") as f:
            rows = [r for r in csv.reader(f) if r and any(c.strip() for c in r)]
    except FileNotFoundError:
        raise ScenarioError(f"{where}: no such file") from None
    except (OSError, UnicodeDecodeError, csv.Error) as e:
        raise ScenarioError(f"{where}: cannot be read ({type(e).__name__})") from None
    if not rows:
        raise ScenarioError(f"{where}: the file is empty (a header row of {', '.join(columns)} expected)")
    header = [c.strip() for c in rows[0]]
    for c in header:
        if header.count(c) > 1:
            raise ScenarioError(f"{where}: column {c!r} appears twice")
        if c not in columns:
            raise ScenarioError(f"{where}: extra column {c!r} (the columns are {', '.join(columns)})")
    for c in columns:
        if c not in header:
            raise ScenarioError(f"{where}: column {c!r} is missing (the columns are {', '.join(columns)})")
    order = [header.index(c) for c in columns]
    data = np.empty((len(rows) - 1, len(columns)))
    for r, row in enumerate(rows[1:], 2):
        if len(row) != len(header):
            raise ScenarioError(f"{where}: row {r} has {len(row)} values, the header {len(header)}")
        for j, col in enumerate(order):
            text = row[col].strip()
            try:
                v = float(text)
            except ValueError:
                raise ScenarioError(f"{where}: row {r}, column {columns[j]}: {text!r} is not a number") from None
            if not math.isfinite(v):
                raise ScenarioError(f"{where}: row {r}, column {columns[j]} is {text} (a finite number needed)")
            data[r - 2, j] = v
    if len(data) < 2:
        raise ScenarioError(f"{where}: needs at least 2 rows of values (has {len(data)})")
    return data


def _per_joint(section: dict, key: str, n: int, default=None) -> tuple[float, ...]:
    v = section.get(key, default)
    if v is None:
        raise ScenarioError(f"reference.{key} is required with reference.waypoints (a number > 0, or one per joint)")
    vals = v if isinstance(v, list) else [v] * n
    if len(vals) != n:
        raise ScenarioError(f"reference.{key} must be a number or a list of {n} numbers (got {v!r})")
    for i, x in enumerate(vals):
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) or not x > 0:
            raise ScenarioError(f"reference.{key}[{i}] must be a finite number > 0 (got {x!r})")
    return tuple(float(x) for x in vals)


def _joint_range(robot, j: int) -> tuple[float, float]:
    lim = robot.limits
    lo, hi = lim.get("lower", [None] * robot.n)[j], lim.get("upper", [None] * robot.n)[j]
    return (-math.inf if lo is None else lo, math.inf if hi is None else hi)


def _urdf_velocity(robot) -> list:
    return list(robot.limits.get("velocity", [None] * robot.n))


def build(section: dict, robot, h: float, n_steps: int) -> Sampled:
    """The file reference of the scenario's [reference] ``section`` (a file key present), checked
    against ``robot``'s joints and limits and against the run (h, n_steps)."""
    kinds = [k for k in FILE_KEYS if k in section]
    if len(kinds) > 1:
        raise ScenarioError("reference: give samples or waypoints, not both")
    key = kinds[0]
    sines = [k for k in section if k not in KEYS]
    if sines:
        raise ScenarioError(f"reference.{sines[0]}: a reference from reference.{key} takes no sines "
                            f"(keys: {', '.join(KEYS)})")
    for k in MOTION_KEYS:
        if key == "samples" and k in section:
            raise ScenarioError(f"reference.{k} applies to reference.waypoints only (a sample file's own "
                                "motion is checked against the URDF velocity limits)")
    name = section[key]
    if not isinstance(name, str) or not name:
        raise ScenarioError(f"reference.{key} must be a file name (got {name!r})")
    path = Path(name)
    try:
        st = path.stat()
    except OSError:
        raise ScenarioError(f"reference.{key} = {name!r}: no such file") from None
    n = robot.n
    limits = None
    if key == "waypoints":
        urdf = _urdf_velocity(robot)
        vel = _per_joint(section, "velocity", n, None if None in urdf else urdf)
        for j, (v, u) in enumerate(zip(vel, urdf)):
            if u is not None and v > u * (1 + VELOCITY_TOL):
                raise ScenarioError(f"reference.velocity[{j}] = {v:g} exceeds joint {robot.joints[j]}'s URDF "
                                    f"velocity limit {u:g}")
        limits = (vel, _per_joint(section, "acceleration", n), _per_joint(section, "jerk", n))
    hold = section.get("hold", 0.0)
    if isinstance(hold, bool) or not isinstance(hold, (int, float)) or not math.isfinite(hold) or hold < 0:
        raise ScenarioError(f"reference.hold must be a number of seconds >= 0 (got {hold!r})")
    ref = _load(key, str(path.absolute()), st.st_mtime_ns, st.st_size, tuple(robot.joints), limits,
                tuple(_joint_range(robot, j) for j in range(n)), float(hold))
    want = section.get("sha256")
    if want is not None and want != ref.sha256:
        raise ScenarioError(f"reference.sha256: {name} has sha256 {ref.sha256[:16]}..., not the recorded "
                            f"{str(want)[:16]}... (the file was edited since it was recorded)")
    last = (n_steps - 1) * h
    if last > ref.end:
        raise ScenarioError(f"horizon: the last control sample at t = {last:.6g} s is beyond the end of the "
                            f"reference (reference.{key} ends at {ref.end:.6g} s); set horizon <= {ref.end:.6g}")
    size = n_steps * 3 * n * 8
    if size > MAX_TABLE_BYTES:
        raise ScenarioError(f"reference.{key}: the table of qd, qd', qd'' over {n_steps} samples would take "
                            f"{size / 2**30:.3g} GiB, over {MAX_TABLE_BYTES / 2**30:g} GiB (reference.MAX_TABLE_BYTES); "
                            "shorten horizon or raise h")
    _check_motion(ref, robot, ref.table(h, n_steps), h, key)
    return ref


def _check_motion(ref: Sampled, robot, table: np.ndarray, h: float, key: str) -> None:
    """The reference at every control sample inside the joint limits and under the URDF velocities."""
    n = ref.n
    q, dq = table[:, :n], table[:, n:2 * n]
    for j, u in enumerate(_urdf_velocity(robot)):
        k = int(np.argmax(np.abs(dq[:, j])))
        if u is not None and abs(dq[k, j]) > u * (1 + VELOCITY_TOL):
            raise ScenarioError(f"reference.{key}: joint {robot.joints[j]}'s velocity reaches {abs(dq[k, j]):.4g} "
                                f"at t = {k * h:.4g} s, over its URDF limit {u:g}")
        lo, hi = _joint_range(robot, j)
        k = int(np.argmax(np.maximum(lo - q[:, j], q[:, j] - hi)))
        if not lo <= q[k, j] <= hi:
            raise ScenarioError(f"reference.{key}: joint {robot.joints[j]} = {q[k, j]:.6g} at t = {k * h:.4g} s "
                                f"is outside its limits [{lo:g}, {hi:g}]")


@functools.lru_cache(maxsize=16)
def _load(key: str, path: str, mtime_ns: int, size: int, joints: tuple, limits, ranges, hold: float) -> Sampled:
    """The reference of one version of a file (cached: a campaign parses its scenario per sample)."""
    data_bytes = Path(path).read_bytes()
    sha = hashlib.sha256(data_bytes).hexdigest()
    columns = (("t",) if key == "samples" else ()) + joints
    data = _read_csv(Path(path), key, columns)
    where = f"reference.{key} = {os.path.basename(path)!r}"
    if key == "samples":
        t, q = data[:, 0], data[:, 1:]
        if t[0] != 0.0:
            raise ScenarioError(f"{where}: t must start at 0 (row 2 has t = {t[0]:g})")
        bad = np.nonzero(np.diff(t) <= 0)[0]
        if bad.size:
            r = int(bad[0])
            raise ScenarioError(f"{where}: t does not increase at row {r + 3} (t = {t[r + 1]:g} after {t[r]:g})")
        times = tuple(float(x) for x in t)
    else:
        q = data
        for r, row in enumerate(q, 2):
            for j, (v, (lo, hi)) in enumerate(zip(row, ranges)):
                if not lo <= v <= hi:
                    raise ScenarioError(f"{where}: row {r}: joint {joints[j]} = {v:g} is outside its limits "
                                        f"[{lo:g}, {hi:g}]")
        ends = np.cumsum([0.0] + [d for _, d in _ruckig(tuple(map(tuple, q)), limits)])
        times = tuple(float(x) for x in ends)
    return Sampled(key, path, sha, joints, times, tuple(tuple(float(x) for x in row) for row in q), limits, hold)


def sha256_of(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()
