"""What makes a URDF well defined for the dynamics (SPEC §8), checked on the raw XML before parsing.

yourdfpy reads numbers with ``float()`` (which takes ``nan`` and ``inf``), falls back to a
recovering XML parser that turns an undefined entity into an empty name, and keeps duplicate
names. Each of those gives silently wrong dynamics, so this module refuses them first, with one
line naming the element and the attribute: malformed XML, duplicate link or joint names, numbers
that are not finite or not of the right count, axes of (nearly) zero length, absurd magnitudes;
and, on the chain, limits and friction that are negative or out of order. Entry names that map to
the same C identifier are refused by :func:`unique_identifiers`.
"""
from __future__ import annotations

import math
import re
from pathlib import Path

from .model import ModelError

MAX_VALUE = 1e6         # |mass|, |inertia|, |origin| (kg, kg m^2, m): beyond this the model is not physical
MIN_AXIS = 1e-6         # shortest joint axis accepted (it is normalised)
UNLIMITED = 1e3         # rad: revolute limits beyond this are the "unlimited" convention (e.g. +-1e16): continuous
TURN = 2 * math.pi      # rad: a continuous joint is locked within +-TURN


def parse_xml(path: Path):
    """The XML tree of ``path`` by a strict parser (no recovery, no network), or a ModelError
    naming the line and the problem (e.g. an undefined entity)."""
    from lxml import etree
    parser = etree.XMLParser(remove_blank_text=True, no_network=True, resolve_entities=True, huge_tree=False)
    try:
        return etree.parse(str(path), parser=parser).getroot()
    except etree.XMLSyntaxError as e:
        raise ModelError(f"{path}: not a readable URDF (XML line {e.lineno}: {e.msg})") from None
    except OSError as e:
        raise ModelError(f"{path}: cannot be read ({e})") from None


def numbers(element, attr: str, where: str, count: int, default: str | None = None) -> list[float]:
    """``count`` finite numbers from ``element``'s attribute ``attr`` (``default`` when absent)."""
    text = element.get(attr, default)
    if text is None:
        raise ModelError(f"{where}: <{element.tag}> has no {attr} attribute")
    parts = text.split()
    try:
        vals = [float(x) for x in parts]
    except ValueError:
        vals = None
    if vals is None or len(vals) != count:
        raise ModelError(f"{where}: <{element.tag} {attr}=\"{text}\"> must be {count} number{'s' * (count > 1)}")
    bad = [v for v in vals if not math.isfinite(v)]
    if bad:
        raise ModelError(f"{where}: <{element.tag} {attr}=\"{text}\"> must be finite")
    return vals


def _bounded(vals, element, attr, where):
    if any(abs(v) > MAX_VALUE for v in vals):
        raise ModelError(f"{where}: <{element.tag} {attr}> must be at most {MAX_VALUE:g} in magnitude "
                         f"(got {max(vals, key=abs):g})")


def _origin(element, where: str) -> None:
    o = element.find("origin")
    if o is not None:
        _bounded(numbers(o, "xyz", where, 3, "0 0 0"), o, "xyz", where)
        numbers(o, "rpy", where, 3, "0 0 0")


def _inertial(link, where: str) -> None:
    inertial = link.find("inertial")
    if inertial is None:
        return
    _origin(inertial, f"{where} <inertial>")
    mass = inertial.find("mass")
    if mass is not None:
        _bounded(numbers(mass, "value", where, 1), mass, "value", where)
    inertia = inertial.find("inertia")
    if inertia is not None:
        for attr in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
            _bounded(numbers(inertia, attr, where, 1, "0"), inertia, attr, where)


def axis_of(joint) -> tuple[list[float], float]:
    """The joint's axis (default 1 0 0) and its length; a zero or denormal axis is refused."""
    where = f"joint {joint.get('name')}"
    el = joint.find("axis")
    if el is None:
        return [1.0, 0.0, 0.0], 1.0
    v = numbers(el, "xyz", where, 3, "1 0 0")
    norm = math.sqrt(sum(x * x for x in v))
    if not norm >= MIN_AXIS:
        raise ModelError(f"{where}: <axis xyz=\"{el.get('xyz')}\"> has length {norm:.3g}; a joint axis must "
                         f"have length >= {MIN_AXIS:g} (it is normalised)")
    return v, norm


def check_tree(root) -> list[str]:
    """Names, numbers and counts of every link and joint; returns notes (non-unit axes normalised)."""
    notes = []
    for kind in ("link", "joint"):
        seen = set()
        for el in root.findall(kind):
            name = el.get("name")
            if not name:
                raise ModelError(f"a <{kind}> has no name")
            if name in seen:
                raise ModelError(f"{kind} {name} is defined twice (names must be unique)")
            seen.add(name)
    for link in root.findall("link"):
        _inertial(link, f"link {link.get('name')}")
    for joint in root.findall("joint"):
        where = f"joint {joint.get('name')}"
        for role in ("parent", "child"):
            el = joint.find(role)
            if el is None or not el.get("link"):
                raise ModelError(f"{where}: <{role} link=...> is missing")
        _origin(joint, where)
        if joint.get("type") in ("revolute", "continuous", "prismatic"):
            _, norm = axis_of(joint)
            if abs(norm - 1.0) > 1e-9:
                notes.append(f"{where}: axis of length {norm:.6g} normalised")
        lim = joint.find("limit")
        for attr in ("effort", "velocity", "lower", "upper"):
            if lim is not None and lim.get(attr) is not None:
                numbers(lim, attr, where, 1)
        dyn = joint.find("dynamics")
        for attr in ("damping", "friction"):
            if dyn is not None and dyn.get(attr) is not None:
                numbers(dyn, attr, where, 1)
    return notes


def position_range(joint) -> tuple[float, float] | None:
    """(lower, upper) of a revolute or prismatic joint with a <limit> (URDF's default for a missing
    one: 0); None for a continuous joint, a joint without <limit>, or a revolute one whose limits
    are beyond +-UNLIMITED rad (taken as continuous). Prismatic limits beyond MAX_VALUE m are refused."""
    where = f"joint {joint.get('name')}"
    lim = joint.find("limit")
    if joint.get("type") not in ("revolute", "prismatic") or lim is None:
        return None
    lo, hi = (numbers(lim, a, where, 1, "0")[0] for a in ("lower", "upper"))
    if lo > hi:
        raise ModelError(f"{where}: <limit lower=\"{lim.get('lower', '0')}\" upper=\"{lim.get('upper', '0')}\">: "
                         "lower must be <= upper (a missing one is 0)")
    if joint.get("type") == "revolute" and max(-lo, hi) > UNLIMITED:
        return None
    if max(-lo, hi) > MAX_VALUE:
        raise ModelError(f"{where}: <limit lower=\"{lim.get('lower', '0')}\" upper=\"{lim.get('upper', '0')}\">: a "
                         f"prismatic joint's limits must be at most {MAX_VALUE:g} m in magnitude")
    return lo, hi


def check_lock(joint, value: float) -> None:
    """A locked joint's value: within its position range (a continuous one: within +-TURN rad)."""
    where = f"--lock {joint.get('name')}={value!r}"
    rng = position_range(joint)
    if rng is None and joint.get("type") == "prismatic":
        rng = (-MAX_VALUE, MAX_VALUE)
    if rng is None:
        if not abs(value) <= TURN:
            raise ModelError(f"{where}: a joint without position limits is locked within +-2 pi rad")
    elif not rng[0] <= value <= rng[1]:
        raise ModelError(f"{where}: outside the joint's limits [{rng[0]!r}, {rng[1]!r}]")


def check_chain_joint(joint) -> None:
    """Limits and friction of a joint on the chain: effort and velocity > 0, lower < upper (URDF's
    default 0 for a missing one), damping and friction >= 0 (each, where given)."""
    where = f"joint {joint.get('name')}"
    lim = joint.find("limit")
    if lim is not None:
        val = {a: numbers(lim, a, where, 1)[0] for a in ("effort", "velocity") if lim.get(a) is not None}
        for a in ("effort", "velocity"):
            if a in val and not val[a] > 0:
                raise ModelError(f"{where}: <limit {a}=\"{lim.get(a)}\"> must be > 0")
        rng = position_range(joint)
        if rng is not None and rng[0] == rng[1]:
            raise ModelError(f"{where}: <limit lower=\"{lim.get('lower', '0')}\" upper=\"{lim.get('upper', '0')}\"> "
                             "is a zero range (a missing one is 0): the joint cannot move; give both limits, or "
                             "lock it with --lock")
    dyn = joint.find("dynamics")
    for a in ("damping", "friction"):
        if dyn is not None and dyn.get(a) is not None and numbers(dyn, a, where, 1)[0] < 0:
            raise ModelError(f"{where}: <dynamics {a}=\"{dyn.get(a)}\"> must be >= 0")


def c_identifier(name: str) -> str:
    """SPEC §8: every character outside [A-Za-z0-9_] becomes _."""
    return re.sub(r"[^A-Za-z0-9_]", "_", name)


def unique_identifiers(entries: list[tuple[str, str]]) -> None:
    """Refuse two entry names that are equal or map to the same C identifier (the generated code,
    the manifest and firmware name parameters by them); ``entries``: (name, where it comes from)."""
    seen: dict[str, tuple[str, str]] = {}
    for e, src in entries:
        c = c_identifier(e)
        if c in seen:
            (a, sa), b = seen[c], e
            same = "are the same name" if a == b else f"map to the same C identifier {c}"
            raise ModelError(f"entries {a} ({sa}) and {b} ({src}) {same}; rename one in the URDF")
        seen[c] = (e, src)


def model_name(text: str) -> str:
    """A valid model name from a robot or file name: C identifier characters, single underscores,
    starting with a letter (CasADi refuses leading, trailing or double underscores)."""
    name = re.sub(r"_+", "_", c_identifier(text)).strip("_")
    return name if re.match(r"[A-Za-z]", name) else f"robot_{name}".rstrip("_")


def check_model_name(name: str, option: str = "--name") -> str:
    if not re.fullmatch(r"[A-Za-z][A-Za-z0-9]*(_[A-Za-z0-9]+)*", name or ""):
        raise ModelError(f"{option} {name!r}: must be a C identifier that starts with a letter, with no "
                         "leading, trailing or double underscore (e.g. my_arm)")
    return name
