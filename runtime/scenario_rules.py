"""SPEC §11: a robot's scenario made from its URDF and generated model, by rules a user can read.

:func:`make` computes every choice (centre, reference, cases, true plant, friction, disturbance,
limits) and the number that justified it; :func:`render` writes them as a commented TOML, with
the gains (the paper's until ``ftsmc tune`` chose them) and any hand-set overrides marked as such.
NumPy and the generated functions only (no SymPy). Deterministic: the same model gives the same file.
"""
from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field

import numpy as np

from . import kinematics
from .robot import Robot
from . import reference as reference_mod
from .scenario import ScenarioError, Sines, anchor, default_data, file_reference, parse, rebase_cases

MARGIN = 0.10                 # of each joint's range, kept free around the reference
MIN_CONDITIONING = 0.05       # sigma_min / sigma_max of the tip Jacobian, at q_c and along the reference
AMPLITUDE = 0.4               # rad (revolute) or share of the range / pi (prismatic): the reference's target
FREQS = (1.0, 0.8, 1.2, 0.9, 1.3, 1.5, 1.1, 0.7, 1.4, 0.6, 1.6, 0.75, 1.25, 0.85, 1.35, 0.95)   # rad/s, distinct
PLANT_SCALES = (1.1, 1.15, 0.9, 1.2, 0.85, 1.3, 1.05, 0.95)   # true/nominal per body, in 0.85-1.3
ACCEL = 1.5                   # N m per kg m^2 of effective inertia: friction and disturbance change q'' by about 1-2 rad/s^2
CASE_ERRORS = (0.2, 0.1, 0.15, 0.05, 0.2)     # rad per joint (prismatic: the same share of the range / pi)
CASE_SIGNS = (lambda j: 1, lambda j: (-1) ** j, lambda j: -1, lambda j: (1, -1, -1, 1)[j % 4], lambda j: (-1) ** (j // 2))
CASE_SPEEDS = (0.0, 0.1, -0.1, 0.15, 0.0)     # q'(0), rad/s (alternating sign over the joints for cases 2, 4)
GOOD = 2.0                    # a centre is taken once its worst conditioning is GOOD x MIN_CONDITIONING
CANDIDATES = 400              # seeded centres tried, from the middle of the ranges outwards
SHRINK = (1.0, 0.5, 0.25)     # the reference's target amplitude times these, until a centre is found
POLISH_EVALUATIONS = 400      # Nelder-Mead's budget when no seeded centre is good enough
TIME_POINTS = 200             # along the reference, for the conditioning check
DEFAULT_VELOCITY = 1.0        # rad/s (m/s) where a URDF joint has no <limit velocity>
HORIZON, H = 10.0, 2e-4


@dataclass
class Choices:
    """Every number of the scenario and why (``why``: key -> comment)."""

    robot: Robot
    q_c: np.ndarray
    amp: np.ndarray
    freq: np.ndarray
    cases: list = field(default_factory=list)
    scale: dict = field(default_factory=dict)
    accel: np.ndarray = None
    inertia: np.ndarray = None               # effective inertia per joint at q_c (see effective_inertia)
    tau_max: list = field(default_factory=list)
    why: dict = field(default_factory=dict)
    conditioning: tuple = (0.0, 0.0)          # at q_c, worst along the reference
    notes: list = field(default_factory=list)


def _ranges(robot: Robot, why: dict, notes: list) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    lim = robot.limits
    lo, hi, vel = [], [], []
    for j, name in enumerate(robot.joints):
        a, b = lim.get("lower", [None] * robot.n)[j], lim.get("upper", [None] * robot.n)[j]
        if a is None or b is None or b <= a:
            a, b = -math.pi, math.pi
            notes.append(f"joint {name}: no position limits (continuous): the centre is chosen in [-pi, pi]")
        v = lim.get("velocity", [None] * robot.n)[j]
        if v is None or not v > 0:
            v = DEFAULT_VELOCITY
            notes.append(f"joint {name}: no <limit velocity>: {DEFAULT_VELOCITY:g} assumed")
        lo.append(a), hi.append(b), vel.append(v)
    return np.array(lo), np.array(hi), np.array(vel)


def _efforts(robot: Robot, tau_max) -> list[float]:
    if tau_max is not None:
        if len(tau_max) != robot.n:
            raise ScenarioError(f"limits.tau_max must be a list of {robot.n} numbers (got {tau_max!r})")
        return [float(v) for v in tau_max]
    effort = robot.limits.get("effort", [None] * robot.n)
    for j, e in enumerate(effort):
        if e is None:
            raise ScenarioError(f"joint {robot.joints[j]} has no <limit effort> in the URDF: give the actuator "
                                f"limits with --set \"limits.tau_max=[...]\" ({robot.n} values, N m)")
    return [float(e) for e in effort]


def _amplitudes(q_c, lo_m, hi_m, vel, freq, target) -> np.ndarray:
    return np.maximum(np.minimum.reduce([target, q_c - lo_m, hi_m - q_c, 0.5 * vel / freq]), 0.0)


def _worst_conditioning(robot, q_c, amp, freq, rows, rank, points: int = TIME_POINTS) -> float:
    t = np.linspace(0.0, HORIZON, points)
    q = np.array([q_c + amp * np.sin(freq * tk) for tk in t])
    return float(kinematics.conditioning(robot, q, rows, rank).min())


def _centre(robot, candidates, target, room, rows, rank) -> tuple:
    """(worst conditioning along the reference, q_c, A, conditioning at q_c) of the first of
    ``candidates`` ((q_c, conditioning at q_c) pairs) whose worst is >= GOOD x MIN_CONDITIONING,
    else of the best."""
    lo_m, hi_m, vel, freq = room
    best = None
    for q_c, c0 in candidates:
        if best is not None and c0 <= best[0]:      # its worst along the reference is <= c0: no better
            continue
        amp = _amplitudes(q_c, lo_m, hi_m, vel, freq, target)
        worst = min(c0, _worst_conditioning(robot, q_c, amp, freq, rows, rank))
        if best is None or worst > best[0]:
            best = (worst, q_c, amp, c0)
        if worst >= GOOD * MIN_CONDITIONING:
            break
    return best


def _polish(robot, q_c, target, room, rows, rank) -> tuple:
    """The centre moved by Nelder-Mead (SciPy) from ``q_c`` to raise the worst conditioning along
    its reference (a coarser time grid while searching, the full one for the result): the last
    resort before refusing an arm whose every seeded centre fell short."""
    from scipy.optimize import minimize
    lo_m, hi_m, vel, freq = room

    def worst(x, points):
        qc = np.clip(x, lo_m, hi_m)
        amp = _amplitudes(qc, lo_m, hi_m, vel, freq, target)
        return min(kinematics.conditioning(robot, qc, rows, rank),
                   _worst_conditioning(robot, qc, amp, freq, rows, rank, points)), qc, amp
    res = minimize(lambda x: -worst(x, TIME_POINTS // 4)[0], q_c, method="Nelder-Mead",
                   options={"maxfev": POLISH_EVALUATIONS, "xatol": 1e-3, "fatol": 1e-5})
    w, qc, amp = worst(res.x, TIME_POINTS)
    return w, qc, amp, kinematics.conditioning(robot, qc, rows, rank)


def make(robot: Robot, tau_max=None, seed: int = 0) -> Choices:
    """The choices of SPEC §11 for ``robot`` (a URDF model with controllers)."""
    if not robot.is_urdf:
        raise ScenarioError(f"robot {robot.name} is planar: SPEC §11 scenarios are made for URDF robots")
    why, notes = {}, []
    n = robot.n
    lo, hi, vel = _ranges(robot, why, notes)
    span = hi - lo
    lo_m, hi_m = lo + MARGIN * span, hi - MARGIN * span
    prismatic = np.array([j["type"] == "prismatic" for j in robot.entry["chain"]])
    target = np.where(prismatic, AMPLITUDE / math.pi * span, AMPLITUDE)
    freq = np.array([FREQS[i % len(FREQS)] * (1 + 0.01 * (i // len(FREQS))) for i in range(n)])
    rows = kinematics.rows_for(robot)
    rank = kinematics.generic_rank(robot, rows)
    if rank == 0:
        raise ScenarioError(f"robot {robot.name}: the tip link {robot.entry.get('tip')}'s point does not move with the "
                            "joints (its Jacobian is zero at every configuration tried), so no reference can be "
                            "checked for singularities; choose a tip link away from the joint axes with --tip")
    rng = np.random.default_rng(seed)
    mid, half = (lo_m + hi_m) / 2, (hi_m - lo_m) / 2
    candidates = [mid + k / CANDIDATES * rng.uniform(-1, 1, n) * half for k in range(CANDIDATES + 1)]
    at = kinematics.conditioning(robot, np.array(candidates), rows, rank).tolist()       # once for every shrink
    candidates = list(zip(candidates, at))
    for shrink in SHRINK:                           # a smaller motion where the full one finds no centre
        worst, q_c, amp, c0 = _centre(robot, candidates, shrink * target, (lo_m, hi_m, vel, freq), rows, rank)
        if worst >= MIN_CONDITIONING:
            break
    polished = worst < MIN_CONDITIONING
    if polished:
        worst, q_c, amp, c0 = _polish(robot, q_c, shrink * target, (lo_m, hi_m, vel, freq), rows, rank)
    if worst < MIN_CONDITIONING:
        raise ScenarioError(f"robot {robot.name}: no centre inside the limits keeps the tip Jacobian's sigma_min/"
                            f"sigma_max >= {MIN_CONDITIONING} along the reference (best {worst:.3g} of "
                            f"{len(candidates)} tried and polished, amplitudes down to {SHRINK[-1]:g} x {AMPLITUDE} rad); lock "
                            "joints that are not the arm's (a gripper) with --lock, or end the chain earlier with --tip")
    what = "6 x n" if rows.stop == 6 else "translational 3 x n"
    why["reference"] = (f"q_c: of {len(candidates)} seeded centres inside the limits with a {MARGIN:.0%} margin, "
                        f"drawn from the middle of the ranges outwards, the first whose {what} tip Jacobian (rank {rank}) keeps "
                        f"sigma_{rank}/sigma_max >= {GOOD * MIN_CONDITIONING:g} along the reference (else the best): "
                        f"{c0:.3g} at q_c, >= {worst:.3g} along it (needed >= {MIN_CONDITIONING})"
                        + ("; none did: the best moved by Nelder-Mead to raise the worst" if polished else ""))
    aim = f"{AMPLITUDE} rad" if shrink == 1 else (f"{shrink * AMPLITUDE:g} rad: with {AMPLITUDE} rad no centre kept "
                                                   f"the conditioning along the reference")
    why["amplitude"] = (f"A_i = min({aim}, room to the limits minus the margin, half the velocity "
                        f"limit / w_i); w_i distinct")
    out = Choices(robot, q_c, amp, freq, why=why, notes=notes, conditioning=(c0, worst))
    out.tau_max = _efforts(robot, tau_max)
    p_nom = np.array([robot.defaults[e] for e in robot.entries("dynamics_mass", "p_arm")])
    N0 = np.asarray(robot.casadi("dynamics_mass")(q_c, p_nom).full(), float)
    _check_mass_matrix(robot, N0)
    out.inertia = effective_inertia(N0)
    out.accel = ACCEL * out.inertia
    out.scale = {b: PLANT_SCALES[k % len(PLANT_SCALES)] for k, b in enumerate(robot.bodies())}
    dq_ref0 = amp * freq
    for k, (mag, sign, speed) in enumerate(zip(CASE_ERRORS, CASE_SIGNS, CASE_SPEEDS)):
        e = np.array([sign(j) * (mag / math.pi * span[j] if prismatic[j] else mag) for j in range(n)])
        e = np.clip(e, 0.9 * (lo - q_c), 0.9 * (hi - q_c))           # q(0) inside the limits
        dq = np.array([speed * (-1) ** j if k in (1, 3) else speed for j in range(n)])
        out.cases.append((q_c + e, dq))
    why["cases"] = (f"q(0) = qd(0) + errors of {min(CASE_ERRORS)}-{max(CASE_ERRORS)} rad per joint "
                    f"(prismatic: the same share of the range / pi), signs varied; qd'(0) = w A = "
                    f"{_fmt_list(dq_ref0)}")
    return out


def _check_mass_matrix(robot: Robot, N0: np.ndarray) -> None:
    """N0 at the centre must be positive definite; else name the first joint from which on the
    links carry no inertia about the axes (a massless tip, a point mass on its axis)."""
    for k in range(robot.n - 1, -1, -1):
        sub = N0[k:, k:]
        ev = np.linalg.eigvalsh((sub + sub.T) / 2)
        if not ev[0] > 1e-12 * max(1.0, float(np.abs(np.diag(N0)).max())):
            body = robot.bodies()[k]
            raise ScenarioError(f"robot {robot.name}: the mass matrix is singular at the reference centre: joint "
                                f"{robot.joints[k]} moves no inertia (link {body} and the links after it are massless "
                                f"or their mass lies on the axis); give link {body} an <inertial>, or end the chain "
                                "before it with --tip")


def effective_inertia(N0: np.ndarray) -> np.ndarray:
    """Per joint i, 1 / max_k |N0^-1|_ki: a torque of d_i per rad/s^2 at joint i changes no joint's q''
    by more than 1 rad/s^2. For a decoupled arm d_i = N0_ii; it is never more than N0_ii, and far
    less where joints are coupled (two coaxial joints, a light wrist on a heavy arm), where sizing by
    diag N0 alone would make a friction reversal of a heavy joint a jump of tens of rad/s^2 in a
    light one's q''."""
    return 1.0 / np.max(np.abs(np.linalg.inv(N0)), axis=0)


def _fmt(v) -> str:
    exact = isinstance(v, Exact)
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, (list, tuple, np.ndarray)):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    v = float(v)
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    text = repr(v) if exact else f"{v:.6g}"
    return text if any(c in text for c in ".en") else text + ".0"


def as_written(v: float) -> float:
    """``v`` as a scenario file keeps it (:func:`_fmt`): tuning checks the gains a folder will run."""
    return float(_fmt(float(v)))


class Exact(float):
    """A value written in full (repr): positions, where the cases' errors are differences of them."""


_BARE = re.compile(r"[A-Za-z0-9_-]+")


def _key(k: str) -> str:
    """A TOML key: bare where TOML allows, else quoted (link names may hold dots, spaces, '#', quotes)."""
    return k if _BARE.fullmatch(k) else json.dumps(k, ensure_ascii=False)


def _fmt_list(v) -> str:
    return _fmt([x if isinstance(x, Exact) else float(x) for x in v])


def _plain(v):
    """``v`` with Exact values as plain floats (six digits, for comments)."""
    return [_plain(x) for x in v] if isinstance(v, (list, tuple)) else float(v) if isinstance(v, Exact) else v


class _Doc:
    """An ordered TOML document: tables of (key, value, comment), each with comment lines above."""

    def __init__(self):
        self.tables: list[tuple[str | None, list[str], list[list]]] = []

    def table(self, name: str | None, *comments: str) -> "_Doc":
        self.tables.append((name, list(comments), []))
        return self

    def set(self, key: str, value, comment: str = "") -> "_Doc":
        self.tables[-1][2].append([key, value, comment])
        return self

    def override(self, over: dict) -> None:
        """Hand-set values replace the rules' in place, each line saying so."""
        for path in _paths(over):
            *tbl, key = path
            name = ".".join(tbl) or None
            value = _get(over, path)
            for tname, _, items in self.tables:
                if tname == name:
                    for item in items:
                        if item[0] == key:
                            item[1], item[2] = value, f"hand-set (the rule gave {_fmt(_plain(item[1]))})"
                            break
                    else:
                        items.append([key, value, "hand-set"])
                    break
            else:
                self.table(name).set(key, value, "hand-set")

    def text(self, cases: list, cases_comment: str) -> str:
        out = []
        for name, comments, items in self.tables:
            out += [f"# {c}" for c in comments]
            if name is not None:
                out.append(f"[{name}]")
            out += [f"{_key(k)} = {_fmt(v)}" + (f"    # {c}" if c else "") for k, v, c in items]
            out.append("")
        out.append(f"# {cases_comment}")
        for q0, dq0, comment in cases:
            out += ["[[cases]]" + (f"    # {comment}" if comment else ""), f"q0 = {_fmt_list(q0)}", f"dq0 = {_fmt_list(dq0)}"]
        return "\n".join(out) + "\n"


def render(ch: Choices, gains: dict | None = None, tuned: dict | None = None, overrides: dict | None = None,
           hand_gains: dict | None = None) -> str:
    """The scenario TOML: every choice with its reason. ``gains``: {"gains": {...}, "controllers":
    {cid: {...}}} (default: the paper's, default.toml); ``tuned``: {cid: comment} for the ones
    ``ftsmc tune`` chose; ``overrides``: hand-set TOML data that replaces the rules' values, each
    line marked as such; ``hand_gains``: table -> names of gains in ``gains`` that were hand-set
    (marked too). The result is checked by parsing it."""
    r, n, a = ch.robot, ch.robot.n, ch.accel
    base = default_data()
    g = gains or {"gains": base["gains"], "controllers": base["controllers"]}
    tuned = tuned or {}
    d = _Doc()
    d.table(None, f"Scenario of {r.name} ({n} joints), made by ftsmc from its URDF by the rules of SPEC §11",
            "(runtime/scenario_rules.py). Joint order = chain order = trajectory.csv columns:",
            "  " + ", ".join(r.joints),
            "Values marked 'hand-set' replace the rules'. Put your own changes in a file given with",
            "--scenario (merged over this one): ftsmc tune rewrites this file.")
    over = dict(overrides or {})
    user_ref = _user_reference(ch, over.pop("reference")) if file_reference(over.get("reference")) else None
    horizon = HORIZON if user_ref is None else min(HORIZON, user_ref[0].end)
    d.set("name", r.name).set("model", r.name).set("horizon", horizon, "s" if horizon == HORIZON else
                                                   "s: the user's reference ends then")
    d.set("h", H, "controller/observer sample time and plant RK4 step, s").set("log_every", 10)
    d.set("settle_tol", 1e-3, "rad")
    d.table("nominal", "Inertial parameters: the URDF's (manifest defaults), each body's 10 entries times its",
            "factor in [<section>.scale] (a density change: same centre of mass, physically consistent).",
            "[nominal]: what the controller knows, the URDF as it is.").set("g", 9.81)
    d.table("plant", "The true plant: every body scaled by a stated factor in 0.85-1.3. Friction and",
            f"disturbance sized by each joint's effective inertia at q_c, d_i = 1 / max_k |N0(q_c)^-1|_ki =",
            f"{_fmt_list(ch.inertia)} kg m^2 (kg for prismatic joints; diag N0 where joints do not couple),",
            f"times {ACCEL} N m per kg m^2: each changes no joint's q'' by more than {ACCEL} rad/s^2.")
    d.set("g", 9.81).set("Fc", list(a), "Coulomb, N m (N)").set("vs", 0.05, "rad/s")
    d.set("Fv", list(a / ACCEL), "viscous, N m s/rad: d_i per rad/s")
    d.table("plant.scale")
    for b, f in ch.scale.items():
        d.set(b, f)
    d.table("limits").set("tau_max", ch.tau_max, "URDF <limit effort> per joint, N m (N)")
    d.table("disturbance", "Sums of sinusoids per joint: x_i(t) = offset_i + sum_j (sin_ij sin(freq_ij t) + "
            "cos_ij cos(freq_ij t)).", "tau_d: a bias and two tones (2 and 3 rad/s) per joint, sized like the friction.")
    d.set("offset", list(a / 2)).set("freq", [[2.0, 3.0]] * n)
    d.set("sin", [[float(x), 0.0] for x in a]).set("cos", [[0.0, float(x) / 2] for x in a])
    if user_ref is None:
        d.table("reference", f"qd_i = q_c,i + A_i sin(w_i t). {ch.why['reference']}.", f"{ch.why['amplitude']}.",
                *[f"note: {x}" for x in ch.notes])
        d.set("offset", [Exact(x) for x in ch.q_c]).set("freq", [[float(w)] for w in ch.freq])
        d.set("sin", [[float(x)] for x in ch.amp]).set("cos", [[0.0]] * n)
    else:
        ref, worst, section = user_ref
        d.table("reference", f"The user's reference (hand-set; a copy kept in this folder, pinned by its sha256): "
                f"{ref.kind}, ending at {ref.end:.6g} s. The tip Jacobian's sigma_min / sigma_max along it >= "
                f"{worst:.3g} (the rules ask >= {MIN_CONDITIONING}).")
        for k, v in section.items():
            d.set(k, v, "hand-set")
    d.table("gains", "Gains: " + ("chosen by ftsmc tune (SPEC §11; the record is in tuning/)." if tuned else
                                  "the paper's (SPEC §5) until ftsmc tune chooses them (SPEC §11)."),
            *([f"proposed: {tuned['proposed']}"] if "proposed" in tuned else []))
    marks = hand_gains or {}
    for k, v in g["gains"].items():
        d.set(k, v, "hand-set" if k in marks.get("gains", ()) else "")
    for cid, tbl in g["controllers"].items():
        d.table(f"controllers.{cid}", *([f"{cid}: {tuned[cid]}"] if cid in tuned else []))
        for k, v in tbl.items():
            d.set(k, v, "hand-set" if k in marks.get(f"controllers.{cid}", ()) else "")
    cases = [([Exact(x) for x in q0], dq0, "") for q0, dq0 in ch.cases]
    cases_comment = f"Five initial states: {ch.why['cases']}."
    if user_ref is not None:
        sines = Sines(tuple(ch.q_c), tuple((float(w),) for w in ch.freq), tuple((float(a),) for a in ch.amp),
                      ((0.0,),) * n, (0.0,) * n)
        moved = rebase_cases({"cases": [{"q0": list(q), "dq0": list(v)} for q, v in ch.cases]}, sines, user_ref[0])
        cases = [([Exact(x) for x in c["q0"]], c["dq0"], "") for c in moved["cases"]]
        cases_comment = (f"Five initial states: {ch.why['cases'].split('; qd')[0]}, from the start of the "
                         "user's reference (the same errors as from the rules' sines).")
    if "cases" in over:
        cases = [(c["q0"], c["dq0"], "hand-set") for c in over.pop("cases")]
        cases_comment = "Initial states: hand-set."
    d.override(over)
    text = d.text(cases, cases_comment)
    import tomllib
    parse(anchor(tomllib.loads(text), r.root), r)     # the file must be a valid scenario of the robot
    return text


def _user_reference(ch: Choices, section: dict) -> tuple:
    """(the file reference, the worst conditioning along it, the section as written) of a hand-set
    [reference] naming a file (relative to the robot's folder)."""
    robot = ch.robot
    ref = reference_mod.build(anchor({"reference": dict(section)}, robot.root)["reference"], robot, H, 1)
    rows = kinematics.rows_for(robot)
    rank = kinematics.generic_rank(robot, rows)
    q = ref.evaluate(np.linspace(0.0, ref.end, TIME_POINTS))[0]
    return ref, float(kinematics.conditioning(robot, np.asarray(q, float), rows, rank).min()), section


def _paths(d: dict, prefix: tuple = ()) -> list[tuple]:
    out = []
    for k, v in d.items():
        out += _paths(v, prefix + (k,)) if isinstance(v, dict) else [prefix + (k,)]
    return out


def _get(d, path: tuple):
    for part in path:
        d = d[part]
    return d
