"""Machine-independent arithmetic for a URDF's constants (SPEC §7: byte-identical regeneration).

Every kinematic constant and merged inertia that reaches generated code is computed here from the
URDF's decimal strings in 256-bit binary arithmetic (mpmath: pure Python, a fixed order of
operations) and rounded to the nearest double once, at the end. NumPy's matrix products go through
the BLAS kernel the CPU selects (FMA or not, another summation order) and its sin/cos through
SIMD code chosen at run time, so their last bits differ from one machine to the next; nothing here
depends on either. A transform is ``(R, p)``: a 3x3 rotation as nested tuples and a translation.
"""
from __future__ import annotations

from decimal import Decimal, InvalidOperation

from mpmath import mp, mpf
from mpmath.libmp import round_nearest, to_float

PREC = 256                  # bits: far beyond double, so rounding once gives a unique double
SNAP = mpf("1e-12")         # SPEC §8: rotation entries this close to 0 or ±1 are exact
RIGHT_ANGLE_DIGITS = 10     # an rpy angle written with this many decimals or more may be a rounded k pi/2

Vec = tuple
Mat = tuple


def _ctx():
    return mp.workprec(PREC)


def parse(text: str | None, count: int, default: str) -> Vec:
    """``count`` numbers from an attribute's decimal text (already checked by urdf_check)."""
    with _ctx():
        return tuple(mpf(x) for x in (text if text is not None else default).split()[:count])


def right_angles(text: str | None) -> Vec:
    """The three angles of an ``rpy`` attribute, each one that is a multiple k pi/2 rounded to the
    decimals it is written with (at least :data:`RIGHT_ANGLE_DIGITS`) taken as exactly k pi/2.

    SPEC §8 snaps rotation entries within 1e-12 of 0 or ±1; ROS's URDFs write pi/2 as
    1.57079632679, whose cosine is 4.9e-12, so that rule alone leaves such joints' rotations dense
    (the UR5's shoulder and wrist, every joint of pybullet's iiwa). The written angle is pi/2 to
    its last digit, so the exact value is the one meant; an angle written with fewer decimals
    (1.5708) is kept as written."""
    angles = parse(text, 3, "0 0 0")
    out = []
    with _ctx():
        for word, x in zip((text or "0 0 0").split()[:3], angles):
            try:
                exponent = Decimal(word).as_tuple().exponent
            except InvalidOperation:
                exponent = 0
            k = int(mp.nint(x / (mp.pi / 2)))
            exact = k * mp.pi / 2
            close = isinstance(exponent, int) and exponent <= -RIGHT_ANGLE_DIGITS
            out.append(exact if close and abs(x - exact) <= mpf(5) * mpf(10) ** (exponent - 1) else x)
    return tuple(out)


def value(x) -> mpf:
    """An exact number from a Python float or a decimal string."""
    with _ctx():
        return mpf(x)


def to_double(x) -> float:
    """The nearest double (ties to even)."""
    return to_float(x._mpf_, rnd=round_nearest) if isinstance(x, mp.mpf) else float(x)


def _dot(a, b):
    s = a[0] * b[0]
    for x, y in zip(a[1:], b[1:]):
        s = s + x * y
    return s


def matmul(A: Mat, B: Mat) -> Mat:
    with _ctx():
        cols = tuple(zip(*B))
        return tuple(tuple(_dot(row, c) for c in cols) for row in A)


def matvec(A: Mat, v: Vec) -> Vec:
    with _ctx():
        return tuple(_dot(row, v) for row in A)


def add(a, b):
    """a + b for numbers, vectors or matrices."""
    with _ctx():
        if not isinstance(a, tuple):
            return a + b
        if isinstance(a[0], tuple):
            return tuple(tuple(x + y for x, y in zip(r, s)) for r, s in zip(a, b))
        return tuple(x + y for x, y in zip(a, b))


def scale(k, a):
    with _ctx():
        if isinstance(a[0], tuple):
            return tuple(tuple(k * x for x in r) for r in a)
        return tuple(k * x for x in a)


def transpose(A: Mat) -> Mat:
    return tuple(zip(*A))


def snap(A):
    """Entries within SNAP of 0, 1 or -1 made exact (a matrix or a vector)."""
    def one(x):
        for t in (0, 1, -1):
            if abs(x - t) <= SNAP:
                return mpf(t)
        return x
    with _ctx():
        if isinstance(A[0], tuple):
            return tuple(tuple(one(x) for x in r) for r in A)
        return tuple(one(x) for x in A)


IDENTITY = ((mpf(1), mpf(0), mpf(0)), (mpf(0), mpf(1), mpf(0)), (mpf(0), mpf(0), mpf(1)))
ZERO3 = (mpf(0), mpf(0), mpf(0))
POSE0 = (IDENTITY, ZERO3)


def rpy(r, p, y) -> Mat:
    """URDF's fixed-axis roll-pitch-yaw: R = Rz(y) Ry(p) Rx(r)."""
    with _ctx():
        cr, sr, cp, sp, cy, sy = mp.cos(r), mp.sin(r), mp.cos(p), mp.sin(p), mp.cos(y), mp.sin(y)
        return ((cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr),
                (sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr),
                (-sp, cp * sr, cp * cr))


def origin(element, snapped: bool) -> tuple[Mat, Vec]:
    """The transform of an ``<origin>`` element (absent: identity)."""
    if element is None:
        return POSE0
    if not snapped:
        return rpy(*parse(element.get("rpy"), 3, "0 0 0")), parse(element.get("xyz"), 3, "0 0 0")
    return snap(rpy(*right_angles(element.get("rpy")))), parse(element.get("xyz"), 3, "0 0 0")


def compose(A, B):
    """A then B: (R_A R_B, R_A p_B + p_A)."""
    return matmul(A[0], B[0]), add(matvec(A[0], B[1]), A[1])


def unit(v: Vec) -> Vec:
    with _ctx():
        n = mp.sqrt(_dot(v, v))
        return tuple(x / n for x in v)


def motion(kind: str, axis: Vec, q) -> tuple[Mat, Vec]:
    """The transform of a (locked) joint of unit ``axis`` at ``q`` (Rodrigues' formula)."""
    with _ctx():
        q = mpf(q)
        if kind in ("revolute", "continuous"):
            a = axis
            K = ((0, -a[2], a[1]), (a[2], 0, -a[0]), (-a[1], a[0], 0))
            return add(add(IDENTITY, scale(mp.sin(q), K)), scale(1 - mp.cos(q), matmul(K, K))), ZERO3
        if kind == "prismatic":
            return IDENTITY, scale(q, axis)
        return POSE0


def spatial_inertia(m, c: Vec, Ic: Mat, pose) -> tuple[mpf, Vec, Mat]:
    """(m, m c_b, I about the body origin) of a point set whose centre is ``c`` and inertia about it
    ``Ic`` (both in the link frame), placed by ``pose`` in the body frame."""
    R, p = pose
    with _ctx():
        cb = add(matvec(R, c), p)
        rot = matmul(matmul(R, Ic), transpose(R))
        cc = _dot(cb, cb)
        shift = tuple(tuple(m * ((cc if i == j else 0) - cb[i] * cb[j]) for j in range(3)) for i in range(3))
        return m, scale(m, cb), add(rot, shift)


def link_inertial(link_el) -> tuple[mpf, Vec, Mat]:
    """(mass, centre, inertia about the centre in the link frame) of a ``<link>``'s ``<inertial>``."""
    inertial = link_el.find("inertial") if link_el is not None else None
    if inertial is None:
        return mpf(0), ZERO3, tuple(ZERO3 for _ in range(3))
    m_el, i_el = inertial.find("mass"), inertial.find("inertia")
    m = parse(m_el.get("value") if m_el is not None else None, 1, "0")[0]
    get = lambda k: parse(i_el.get(k) if i_el is not None else None, 1, "0")[0]
    ixx, ixy, ixz, iyy, iyz, izz = (get(k) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"))
    Ic = ((ixx, ixy, ixz), (ixy, iyy, iyz), (ixz, iyz, izz))
    R, c = origin(inertial.find("origin"), snapped=False)
    return m, c, matmul(matmul(R, Ic), transpose(R))
