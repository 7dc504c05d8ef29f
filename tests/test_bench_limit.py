"""The issue-26 parts of ``ftsmc bench``: the iiwa as a bench robot (its generated functions
against Pinocchio's own model of pybullet's URDF), the naive CasADi Jacobian contender, the growth
of the derivatives and its fitted exponent, and the instruction-cache knee finder."""
import math

import numpy as np
import pytest

from ftsmc.runtime import robot as robot_mod
from ftsmc.runtime.bench import derivatives, growth, iiwa, robots

pin = pytest.importorskip("pinocchio", reason="Pinocchio is the reference: pip install 'ftsmc[bench]'")
TOL = 1e-12                                       # max |a - b| / max(1, max |a|)


def _rel(a, b) -> float:
    a, b = np.ravel(a), np.ravel(b)
    return float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(a)))))


@pytest.fixture(scope="module")
def iiwa_folder(tmp_path_factory):
    try:
        return iiwa.make_folder(tmp_path_factory.mktemp("iiwa"))
    except robots.Skip as e:
        pytest.skip(str(e))


@pytest.fixture(scope="module")
def iiwa_pin(iiwa_folder):
    """Pinocchio's model of the same URDF (gravity 9.81 along -z) and the robot folder. The joint
    rotations are those of the manifest's chain: ftsmc reads the URDF's rpy 1.57079632679 and
    3.14159265359 (5e-12 rad off pi/2 and pi) as the exact values (``exact.right_angles``), so every
    entry is 0 or ±1 (asserted); everything else is Pinocchio's own reading of the file."""
    model = pin.buildModelFromUrdf(str(iiwa.urdf()))
    model.gravity.linear[:] = [0, 0, -9.81]
    rb = robot_mod.load(str(iiwa_folder))
    for i, j in enumerate(rb.entry["chain"], start=1):
        assert model.names[i] == j["joint"]
        M = model.jointPlacements[i]
        assert np.allclose(M.rotation, j["R"], atol=1e-10) and np.allclose(M.translation, j["p"], atol=1e-15)
        assert set(np.ravel(j["R"])) <= {0.0, 1.0, -1.0}, j["R"]
        model.jointPlacements[i] = pin.SE3(np.array(j["R"]), M.translation)
    return model, rb


def _friction(rb, n):
    """(Fc, vs, Fv) the baked functions fold in, in joint order."""
    baked, joints = rb.entry["baked"], [j["joint"] for j in rb.entry["chain"]]
    return (np.array([baked[f"Fc.{j}"] for j in joints]), baked["vs"], np.array([baked[f"Fv.{j}"] for j in joints]))


def test_iiwa_functions_equal_pinocchio(iiwa_pin):
    """baked and symbolic forward, inverse and dforward of the iiwa = Pinocchio's aba, rnea and
    computeABADerivatives (friction Fc tanh(q'/vs) + Fv q' off tau) to 1e-12 on random states."""
    model, rb = iiwa_pin
    n = model.nv
    assert n == rb.n == 7
    data = model.createData()
    Fc, vs, Fv = _friction(rb, n)
    fb, fs, ib, db = (rb.cfunction(k) for k in ("baked_forward", "dynamics_forward", "baked_inverse", "baked_dforward"))
    p_arm = [np.array([rb.entry["baked"][e] for e in rb.entries("dynamics_forward", port)])
             for port in ("p_arm", "p_friction")]
    rng = np.random.default_rng(26)
    for _ in range(10):
        q, dq, tau = rng.uniform(-np.pi, np.pi, n), rng.uniform(-2, 2, n), rng.uniform(-20, 20, n)
        F = Fc * np.tanh(dq / vs) + Fv * dq
        want = pin.aba(model, data, q, dq, tau - F)
        assert _rel(want, fb(q, dq, tau)[0]) < TOL
        assert _rel(want, fs(q, dq, tau, *p_arm)[0]) < TOL
        assert _rel(pin.rnea(model, data, q, dq, want), ib(q, dq, want)[0]) < TOL
        a_dq, a_dv, a_dt = (np.array(m) for m in pin.computeABADerivatives(model, data, q, dq, tau - F))
        dF = Fc * (1 - np.tanh(dq / vs) ** 2) / vs + Fv
        got = db(q, dq, tau)
        for w, g in zip((want, a_dq, a_dv - a_dt @ np.diag(dF), a_dt), got):
            assert _rel(w, g) < TOL


def test_naive_jacobian_is_the_derivative_of_the_forward_function(iiwa_pin):
    """CasADi's jacobian of the baked forward = the generated baked dforward (dense outputs)."""
    _, rb = iiwa_pin
    f = derivatives.naive_jacobian(rb.casadi("baked_forward"), "t_jac")
    d = rb.casadi("baked_dforward")
    rng = np.random.default_rng(3)
    for _ in range(3):
        x = [rng.uniform(-2, 2, 7) for _ in range(3)]
        for a, b in zip(f(*x), d(*x)):
            assert a.is_dense() and a.shape == b.shape and _rel(np.array(b), np.array(a)) < TOL


def test_growth_exponent_is_the_least_squares_slope(tmp_path):
    """The derivative counts of two chains, recomputed here, give the exponent the growth section
    reports; and fitted_exponent is the least-squares slope of log count over log n."""
    from ftsmc.derive.robots import from_urdf
    rng = np.random.default_rng(5)
    rows = {}
    for n in (3, 6):
        (tmp_path / f"c{n}.urdf").write_text(growth.chain_urdf(n, rng))
        rows[n] = growth.counts(from_urdf(tmp_path / f"c{n}.urdf"))
        assert rows[n]["dforward"] >= rows[n]["dforward_baked"] > rows[n]["ftsmc_baked"] > 0
    want = math.log(rows[6]["dforward"] / rows[3]["dforward"]) / math.log(2)
    got = growth.fitted_exponent([3, 6], [rows[3]["dforward"], rows[6]["dforward"]], from_n=3)
    assert got == pytest.approx(want, rel=1e-12) and 1.5 < got < 3.5
    ns = [4, 6, 8, 12, 16]
    assert growth.fitted_exponent(ns, [7.0 * n ** 2.3 for n in ns]) == pytest.approx(2.3, rel=1e-9)
    assert growth.fitted_exponent([2, 4, 8], [1, 10, 40], from_n=4) == pytest.approx(2.0, rel=1e-12)
    assert growth.fitted_exponent([2, 4], [5, 9]) is None                  # one size at n >= 4


def test_knee_finder_finds_a_known_knee():
    """Two levels with 5% noise and a step of 2x between 40 and 50 KB: the knee is found there."""
    from ftsmc.runtime.bench.knee import find_knee
    rng = np.random.default_rng(7)
    sizes = np.array([3, 6, 10, 15, 22, 30, 40, 50, 70, 100, 140, 200, 300], float)
    values = np.where(sizes < 45, 0.1, 0.2) * rng.uniform(0.95, 1.05, sizes.size)
    k = find_knee(sizes, values)
    assert k["found"] and (k["below"], k["above"]) == (40, 50) and k["knee"] == pytest.approx(math.sqrt(2000))
    assert 1.8 < k["jump"] < 2.2
    order = rng.permutation(sizes.size)                         # the order of the points does not matter
    assert find_knee(sizes[order], values[order]) == k
    flat = find_knee(sizes, 0.1 * rng.uniform(0.95, 1.05, sizes.size))
    assert flat is not None and not flat["found"] and flat["jump"] < 1.3
    assert find_knee([1, 2, 3], [1, 1, 2]) is None


def test_knee_points_take_the_sincos_time_off(tmp_path):
    """A point's ns per operation: (ns - trig/2 x the sin/cos pair) / (arithmetic - trig)."""
    from ftsmc.runtime.bench import knee
    c = {"n_instructions": 120, "arithmetic": 100, "trig": 10}
    p = knee._point("f", c, 4096, 200.0, 8.0, "f")
    assert p["ns_per_op"] == pytest.approx((200 - 5 * 8) / 90)
    fs = {}
    (tmp_path / "c2.urdf").write_text(growth.chain_urdf(2, np.random.default_rng(2)))
    from ftsmc.derive.robots import from_urdf
    growth.counts(from_urdf(tmp_path / "c2.urdf"), fs)
    pts = knee.chain_points({2: fs}, bench_modes(), tmp_path, 8.0)
    assert {p["name"] for p in pts} == {"knee_chain2_forward", "knee_chain2_dforward"}
    for p in pts:
        f = fs[p["name"].split("_")[-1]]
        assert p["n_instructions"] == f.n_instructions() and p["text"] > 0 and p["ns"] > 0


def bench_modes():
    from ftsmc.runtime.bench.harness import Modes
    return Modes(True)


def test_iiwa_without_pybullet_says_how_to_install(monkeypatch, tmp_path):
    """No pybullet_data: one line naming the extra, and the bench records it instead of the iiwa."""
    from ftsmc.runtime.bench import cli, report_limit
    monkeypatch.setattr(iiwa.util, "find_spec", lambda name: None)
    with pytest.raises(robots.Skip, match=r"pip install 'ftsmc\[bench\]'"):
        iiwa.urdf()
    res = {}
    assert cli.bench_iiwa(res, tmp_path) == [] and res["iiwa"] == {"not_measured": iiwa.MISSING}
    lines = report_limit.section(res)
    assert any(line.startswith("| iiwa | – | not measured: pybullet is not installed") for line in lines)
