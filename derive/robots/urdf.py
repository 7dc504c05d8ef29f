"""Serial chains from URDF (SPEC §8), parsed with yourdfpy (no meshes loaded).

Fixed joints, locked joints and every link off the chain are merged into the moving body they
hang from; the chain's kinematic constants become exact SymPy numbers (rotation entries within
``exact.SNAP`` of 0 or ±1 snapped), its inertial parameters stay symbols with the URDF's values as
defaults. Every such constant is computed by :mod:`.exact` from the URDF's decimal text and
rounded once, so the generated files are the same bytes on every machine.
"""
from __future__ import annotations

import logging
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import sympy as sp

from .. import spatial
from . import exact
from ..program import Program
from .model import Body, Chain, Joint, ModelError, RobotModel, friction
from .urdf_check import UNLIMITED, c_identifier, check_chain_joint, check_lock, check_model_name, check_tree, \
    model_name as _model_name, parse_xml, position_range, unique_identifiers

MAX_JOINTS = 16         # chain length limit (derivation cost grows as n^3 for B)
INERTIAL = ("m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")   # Pinocchio's order
DEFAULT_G, DEFAULT_VS = 9.81, 0.05
_MOVABLE = ("revolute", "continuous", "prismatic")


def _load(path: Path):
    """(yourdfpy robot, strict XML root, notes): the XML is checked first (urdf_check)."""
    try:
        import yourdfpy
    except ModuleNotFoundError:
        raise ModelError("reading URDF needs yourdfpy: pip install yourdfpy") from None
    if not path.exists():
        raise ModelError(f"--urdf {path}: no such file")
    if not path.is_file():
        raise ModelError(f"--urdf {path}: not a regular file (a folder, a device or a pipe)")
    xml = parse_xml(path)
    if xml.tag != "robot":
        raise ModelError(f"{path}: the root element is <{xml.tag}>, not <robot>")
    notes = check_tree(xml)
    logging.getLogger("yourdfpy").setLevel(logging.CRITICAL)
    try:
        robot = yourdfpy.URDF.load(str(path), build_scene_graph=False, load_meshes=False,
                                   build_collision_scene_graph=False, load_collision_meshes=False).robot
    except Exception as e:                                   # yourdfpy raises many kinds
        raise ModelError(f"{path}: not a readable URDF ({type(e).__name__}: {str(e).splitlines()[0]})") from None
    if robot is None or not robot.links:
        raise ModelError(f"{path}: no <link> elements")
    return robot, xml, notes


def _check_inertial(link, physical: bool = True) -> tuple[float, np.ndarray, np.ndarray]:
    """(mass, centre of mass, inertia about it) in the link frame; refuses unphysical values
    (``physical``: not for links of the fixed base, whose inertia never enters the dynamics)."""
    if link.inertial is None:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    m = float(link.inertial.mass or 0.0)
    T = np.asarray(link.inertial.origin if link.inertial.origin is not None else np.eye(4), float)
    Ic = np.asarray(link.inertial.inertia if link.inertial.inertia is not None else np.zeros((3, 3)), float)
    if not (np.isfinite(m) and np.all(np.isfinite(T)) and np.all(np.isfinite(Ic))):
        raise ModelError(f"link {link.name}: inertial values must be finite")
    if not physical:
        return m, T[:3, 3].copy(), Ic
    if m < 0:
        raise ModelError(f"link {link.name}: mass must be >= 0 (got {m:g})")
    ev = np.linalg.eigvalsh((Ic + Ic.T) / 2)
    tol = 1e-12 * max(1.0, float(np.abs(ev).max()))
    if ev.min() < -tol:
        raise ModelError(f"link {link.name}: inertia is not positive semi-definite (eigenvalues {', '.join(f'{e:.3g}' for e in ev)})")
    a, b, c = ev
    if a + b < c - tol:
        raise ModelError(f"link {link.name}: inertia violates the triangle inequality "
                         f"(principal moments {a:.3g} + {b:.3g} < {c:.3g})")
    if m == 0 and ev.max() > tol:
        raise ModelError(f"link {link.name}: a massless link cannot have rotational inertia")
    R = T[:3, :3]
    return m, T[:3, 3].copy(), R @ Ic @ R.T


def _axis(joint_el) -> tuple:
    """The unit axis of a ``<joint>`` (URDF's default 1 0 0), exactly."""
    el = joint_el.find("axis")
    return exact.unit(exact.parse(el.get("xyz") if el is not None else None, 3, "1 0 0"))


def _num(x) -> sp.Expr:
    """A constant of the chain as SymPy takes it: the nearest double of ``x``, exact."""
    x = exact.to_double(x)
    return sp.Integer(int(x)) if x.is_integer() else sp.Float(x, 17)


def _tree(robot, path):
    links = {lk.name: lk for lk in robot.links}
    parent_of = {}
    for jt in robot.joints:
        for role, name in (("parent", jt.parent), ("child", jt.child)):
            if name not in links:
                raise ModelError(f"joint {jt.name}: {role} link {name!r} is not defined")
        if jt.child in parent_of:
            raise ModelError(f"link {jt.child} has two parent joints ({parent_of[jt.child].name}, {jt.name}): "
                             "kinematic loops are not supported")
        parent_of[jt.child] = jt
        if jt.type in ("floating", "planar"):
            raise ModelError(f"joint {jt.name}: type {jt.type} is not supported (revolute, continuous, prismatic, fixed)")
        if jt.type not in _MOVABLE + ("fixed",):
            raise ModelError(f"joint {jt.name}: unknown type {jt.type!r}")
    roots = [n for n in links if n not in parent_of]
    if len(roots) != 1:
        if not roots:
            raise ModelError(f"{path}: every link has a parent joint (kinematic loop through joint {robot.joints[0].name})")
        raise ModelError(f"{path}: several root links ({', '.join(sorted(roots))}); a URDF tree has one")
    children = {n: [] for n in links}
    for jt in robot.joints:
        children[jt.parent].append(jt)
    seen, stack = set(), [roots[0]]
    while stack:
        n = stack.pop()
        seen.add(n)
        stack.extend(j.child for j in children[n])
    if len(seen) != len(links):
        lost = sorted(set(links) - seen)
        raise ModelError(f"joint {parent_of[lost[0]].name}: kinematic loop (link {lost[0]} is not reachable from root {roots[0]})")
    return links, parent_of, children, roots[0]


def _path(link: str, parent_of: dict) -> list:
    out = []
    while link in parent_of:
        out.append(parent_of[link])
        link = parent_of[link].parent
    return out[::-1]


def _chain_joints(links, parent_of, children, tip, locked):
    movable = lambda j: j.type in _MOVABLE and j.name not in locked
    if tip is not None:
        if tip not in links:
            raise ModelError(f"--tip {tip}: no link of that name")
        joints = [j for j in _path(tip, parent_of) if movable(j)]
        if not joints:
            raise ModelError(f"--tip {tip}: no movable joint between the root and it (a chain needs one)")
        return joints, tip
    leaves = sorted(n for n in links if not children[n])
    chains = {}
    for leaf in leaves:
        js = tuple(j.name for j in _path(leaf, parent_of) if movable(j))
        if js:
            chains.setdefault(js, leaf)
    maximal = [c for c in chains if not any(len(o) > len(c) and o[:len(c)] == c for o in chains)]
    if not maximal:
        raise ModelError("the URDF has no movable (revolute, continuous, prismatic) joint")
    if len(maximal) > 1:
        raise ModelError(f"several tips ({', '.join(sorted(chains[c] for c in maximal))}): choose one with --tip LINK")
    names = set(maximal[0])
    return [j for j in _path(chains[maximal[0]], parent_of) if j.name in names], chains[maximal[0]]


def from_urdf(path, name: str | None = None, tip: str | None = None, lock: dict | None = None) -> RobotModel:
    """The serial chain of the URDF at ``path`` from its root to ``tip`` (default: the only leaf
    reached through movable joints), with joints in ``lock`` (name -> value) and every movable
    joint off the chain held fixed (at 0 unless given)."""
    path = Path(path)
    robot, xml, notes = _load(path)
    lock = dict(lock or {})
    links, parent_of, children, root = _tree(robot, path)
    joints_by_name = {j.name: j for j in robot.joints}
    for jn, v in lock.items():
        if jn not in joints_by_name or joints_by_name[jn].type not in _MOVABLE:
            raise ModelError(f"--lock {jn}: no movable joint of that name")
        if not np.isfinite(v):
            raise ModelError(f"--lock {jn}={v}: the value must be finite")
    xml_joints = {el.get("name"): el for el in xml.findall("joint")}
    for jn, v in lock.items():
        check_lock(xml_joints[jn], v)
    chain_joints, tip_link = _chain_joints(links, parent_of, children, tip, lock)
    for j in chain_joints:
        check_chain_joint(xml_joints[j.name])
        if j.type == "revolute" and position_range(xml_joints[j.name]) is None and j.limit is not None:
            notes.append(f"joint {j.name}: limits beyond +-{UNLIMITED:g} rad (the 'unlimited' convention): taken as continuous")
    if len(chain_joints) > MAX_JOINTS:
        raise ModelError(f"the chain has {len(chain_joints)} movable joints; at most {MAX_JOINTS} are supported")
    for j in chain_joints:
        if j.mimic is not None:
            raise ModelError(f"joint {j.name}: mimic joints are not supported on the chain (lock it with --lock)")
    model_name = check_model_name(name) if name is not None else _model_name(robot.name or path.stem)

    on_chain = {j.name: k + 1 for k, j in enumerate(chain_joints)}
    xml_links = {el.get("name"): el for el in xml.findall("link")}
    held = _held(joints_by_name, on_chain, lock)
    owner, pose = {root: 0}, {root: exact.POSE0}       # link -> body index (0: fixed base), pose in its frame
    order = [root]
    for link in order:
        for jt in children[link]:
            el = xml_joints[jt.name]
            T = exact.compose(pose[link], exact.origin(el.find("origin"), snapped=True))
            if jt.name in on_chain:
                owner[jt.child], pose[jt.child] = on_chain[jt.name], exact.POSE0
            else:
                owner[jt.child] = owner[link]
                pose[jt.child] = exact.compose(T, exact.motion(jt.type, _axis(el), held(jt.name)))
            order.append(jt.child)

    n = len(chain_joints)
    zero3 = exact.ZERO3
    mass, first, rot = [exact.value(0)] * (n + 1), [zero3] * (n + 1), [(zero3,) * 3] * (n + 1)
    ignored = []
    for link in order:
        m, _, Ic = _check_inertial(links[link], physical=owner[link] != 0)     # checks; values below
        if owner[link] == 0:
            if m != 0 or np.any(Ic):
                ignored.append(link)
            continue
        if m == 0:
            continue
        m, c, Ic = exact.link_inertial(xml_links[link])
        m, mc, I = exact.spatial_inertia(m, c, Ic, pose[link])
        k = owner[link]
        mass[k], first[k], rot[k] = exact.add(mass[k], m), exact.add(first[k], mc), exact.add(rot[k], I)

    for k in range(1, n + 1):               # bodies k..n without inertia: joint k moves nothing
        if not any(mass[i] or any(x for row in rot[i] for x in row) for i in range(k, n + 1)):
            link = chain_joints[k - 1].child
            raise ModelError(f"link {link} (moved by joint {chain_joints[k - 1].name}) and every link after it have no mass "
                             f"and no inertia: the mass matrix is singular; give {link} an <inertial>, or end the "
                             f"chain before it with --tip")
    zero = sp.S.Zero
    joints, bodies, params, defaults = [], [], [], {}
    for k, jt in enumerate(chain_joints, 1):
        el = xml_joints[jt.name]
        R, p = exact.compose(pose[jt.parent], exact.origin(el.find("origin"), snapped=True))
        axis = exact.snap(_axis(el))
        joints.append(Joint(jt.name, "prismatic" if jt.type == "prismatic" else "revolute",
                            tuple(tuple(_num(x) for x in row) for row in exact.snap(R)), tuple(_num(x) for x in p),
                            tuple(_num(x) for x in axis)))
        body = jt.child
        syms = [sp.Symbol(f"{body}.{e}", real=True) for e in INERTIAL]
        m, mcx, mcy, mcz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz = syms
        bodies.append(Body(body, m, (mcx, mcy, mcz), ((Ixx, Ixy, Ixz), (Ixy, Iyy, Iyz), (Ixz, Iyz, Izz))))
        I = rot[k]
        for s, v in zip(syms, (mass[k], *first[k], I[0][0], I[0][1], I[1][1], I[0][2], I[1][2], I[2][2])):
            defaults[s.name] = exact.to_double(v)
        params += syms
    g = sp.Symbol("g", positive=True)
    params.append(g)
    defaults["g"] = DEFAULT_G
    chain = Chain(tuple(joints), tuple(bodies), (zero, zero, -sp.S.One), g)

    names = tuple(j.name for j in chain_joints)
    q = tuple(sp.Symbol(f"q_{c_identifier(j)}", real=True) for j in names)
    dq = tuple(sp.Symbol(f"dq_{c_identifier(j)}", real=True) for j in names)
    fp, F = friction(list(names), dq, planar=False)
    unique_identifiers([(s.name, f"link {s.name.rsplit('.', 1)[0]}" if "." in s.name else "gravity") for s in params]
                       + [(s.name, f"joint {s.name.split('.', 1)[1]}" if "." in s.name else "friction") for s in fp])
    if ignored:
        notes.append(f"link{'s' * (len(ignored) > 1)} {', '.join(ignored)} of the fixed base: inertia ignored "
                     "(it never enters the dynamics)")
    for j in chain_joints:
        dyn = j.dynamics
        defaults[f"Fc.{j.name}"] = float(getattr(dyn, "friction", None) or 0.0) if dyn is not None else 0.0
        defaults[f"Fv.{j.name}"] = float(getattr(dyn, "damping", None) or 0.0) if dyn is not None else 0.0
    defaults["vs"] = DEFAULT_VS
    model = spatial_model(model_name, names, q, dq, tuple(params), fp, F, chain)
    info = {"source": "urdf", "urdf": f"{model_name}/{model_name}.urdf", "root": root,
            "tip": tip_link, "locked": {k: float(v) for k, v in sorted(lock.items())},
            "tip_pose": _pose_json(pose[tip_link]),
            "gravity": [0.0, 0.0, -1.0],
            "chain": [{"joint": j.name, "type": j.type, "body": b.name,
                       "R": [[float(x) for x in row] for row in j.R], "p": [float(x) for x in j.p],
                       "axis": [float(x) for x in j.axis]} for j, b in zip(joints, bodies)],
            "limits": {key: [_limit(j, key, xml_joints[j.name]) for j in chain_joints]
                       for key in ("effort", "velocity", "lower", "upper")},
            **({"notes": notes} if notes else {})}
    return replace(model, defaults=defaults, info=info, files={info["urdf"]: path.read_bytes()})


def _pose_json(T) -> dict:
    """A link's pose in the frame of the body it belongs to (the tip frame, for kinematics)."""
    R, p = T
    return {"R": [[exact.to_double(x) for x in row] for row in exact.snap(R)], "p": [exact.to_double(x) for x in p]}


def _limit(jt, key: str, xml):
    """A chain joint's limit ``key`` (lower, upper: see urdf_check.position_range; None: none)."""
    if key in ("lower", "upper"):
        rng = position_range(xml)
        return None if rng is None else rng[key == "upper"]
    lim = jt.limit
    v = getattr(lim, key, None) if lim is not None else None
    return None if v is None else float(v)


def _held(joints: dict, on_chain: dict, lock: dict):
    """name -> the value a joint off the chain is held at: its --lock value, else 0; a mimic joint
    follows its leader (multiplier x leader + offset), and a lock that contradicts that is refused."""
    def value(name, seen=()):
        jt = joints[name]
        if jt.mimic is None or jt.type not in _MOVABLE:
            return float(lock.get(name, 0.0))
        leader = jt.mimic.joint
        if leader not in joints or leader in seen:
            raise ModelError(f"joint {name}: <mimic joint=\"{leader}\"> is not a joint of a mimic chain without loops")
        if leader in on_chain:
            raise ModelError(f"joint {name} mimics joint {leader} of the chain (it would move with it): lock "
                             f"{leader} with --lock, or end the chain before it with --tip")
        v = float(jt.mimic.multiplier if jt.mimic.multiplier is not None else 1.0) * value(leader, seen + (name,)) \
            + float(jt.mimic.offset or 0.0)
        if name in lock and not math.isclose(lock[name], v, rel_tol=1e-12, abs_tol=1e-12):
            raise ModelError(f"--lock {name}={lock[name]!r}: joint {name} mimics {leader}, so it is held at {v!r}; "
                             f"lock {leader} instead")
        return v
    return value


def spatial_model(name, joints, q, dq, params, fp, F, chain: Chain) -> RobotModel:
    """A :class:`RobotModel` whose dynamics all come from the recursive algorithms of
    :mod:`ftsmc.derive.spatial` on ``chain`` (one straight-line program, pruned per function)."""
    prog = Program()
    kin = spatial.kinematics(prog, chain, q)
    N = spatial.crba(prog, chain, kin, q)
    B = spatial.coriolis(prog, chain, kin, dq)
    zeros = [sp.S.Zero] * len(q)
    G = sp.Matrix(spatial.rnea(prog, chain, kin, zeros, zeros))
    h = sp.Matrix(spatial.rnea(prog, chain, kin, dq, zeros))
    T, V = spatial.energy(prog, chain, kin, dq)
    return RobotModel(name, "urdf", tuple(joints), q, dq, params, fp, F, chain, tuple(prog.defs), T, V, N, B, G, h)
