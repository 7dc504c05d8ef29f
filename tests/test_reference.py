"""Issue 25 item 1: a reference from the user's task ([reference] samples / waypoints), checked
against independent references: the function the samples were taken from, finite differences of
the logged reference, the closed-form duration of a jerk-limited rest-to-rest move, the Python
loop against the C loop; every bad file refused in one line (exit 2)."""
import math

import numpy as np
import pytest

from ftsmc.runtime import cli, reference, scenario, simulate

pytest.importorskip("ruckig", reason="waypoints need ruckig: pip install 'ftsmc[reference]'")

UR5 = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"]
WAYPOINTS = [[0.0, -1.2, 1.4, -1.6, -1.5, 0.0], [0.6, -1.0, 1.1, -1.3, -1.2, 0.4], [-0.3, -1.5, 1.8, -1.9, -1.7, -0.3]]
ACC, JERK = [3.0, 3.0, 3.0, 4.0, 4.0, 4.0], 20.0


def _csv(path, header, rows):
    path.write_text(",".join(header) + "\n" + "".join(",".join(repr(float(v)) for v in r) + "\n" for r in rows))
    return path


def _toml(path, body):
    path.write_text(body)
    return path


def _waypoints(tmp_path, rows=WAYPOINTS, horizon=3.0, hold=1.0):
    _csv(tmp_path / "wp.csv", UR5, rows)
    return _toml(tmp_path / "wp.toml", f'horizon = {horizon}\n[reference]\nwaypoints = "wp.csv"\n'
                                      f"acceleration = {ACC}\njerk = {JERK}\nhold = {hold}\n")


def _samples_arm2pm(tmp_path, rate=100.0, end=3.0, name="s"):
    """Samples of qd = [0.3 sin(1.3 t) + 0.1 t, cos(0.7 t)] at ``rate`` Hz (the paper's arm)."""
    t = np.arange(0.0, end + 1e-9, 1.0 / rate)
    q = np.column_stack([0.3 * np.sin(1.3 * t) + 0.1 * t, np.cos(0.7 * t)])
    _csv(tmp_path / f"{name}.csv", ["t", "joint1", "joint2"], np.column_stack([t, q]))
    return _toml(tmp_path / f"{name}.toml", f'horizon = {end - 0.5}\n[reference]\nsamples = "{name}.csv"\n')


def _truth(t):
    q = np.column_stack([0.3 * np.sin(1.3 * t) + 0.1 * t, np.cos(0.7 * t)])
    dq = np.column_stack([0.39 * np.cos(1.3 * t) + 0.1, -0.7 * np.sin(0.7 * t)])
    ddq = np.column_stack([-0.507 * np.sin(1.3 * t), -0.49 * np.cos(0.7 * t)])
    return q, dq, ddq


def test_arm2pm_joint_names():
    assert scenario.load().robot.joints == ["joint1", "joint2"]


def test_samples_interpolate_through_the_samples_and_differentiate_like_the_function(tmp_path):
    scen = scenario.load(_samples_arm2pm(tmp_path))
    ref = scen.reference
    assert isinstance(ref, reference.Sampled) and ref.kind == "samples"
    t = np.asarray(ref.times)
    q, _, _ = ref.evaluate(t)
    np.testing.assert_allclose(q, np.asarray(ref.points), rtol=0, atol=1e-14)    # through every sample
    np.testing.assert_allclose(q, _truth(t)[0], rtol=0, atol=1e-15)
    tt = np.linspace(0.2, 2.8, 777)                       # between the samples: the spline vs the function
    for got, want, tol in zip(ref.evaluate(tt), _truth(tt), (1e-8, 1e-6, 1e-4)):
        assert np.max(np.abs(got - want)) < tol


def test_logged_reference_derivatives_match_finite_differences(tmp_path):
    """On the C loop's log: qd' = the centred difference of qd, qd'' = that of qd' (O(h^2))."""
    scen = scenario.load(_samples_arm2pm(tmp_path)).replace(log_every=1, horizon=1.0)
    tr = simulate.simulate(scen, "proposed", 1, backend="c")
    h = scen.h
    fd_v = (tr.qd[2:] - tr.qd[:-2]) / (2 * h)
    assert np.max(np.abs(fd_v - tr.dqd[1:-1])) < 1e-7
    table = scen.reference.table(scen.h, scen.n_steps)
    fd_a = (table[2:, 2:4] - table[:-2, 2:4]) / (2 * h)
    assert np.max(np.abs(fd_a - table[1:-1, 4:6])) < 1e-5
    np.testing.assert_array_equal(tr.qd, table[:, :2])    # the loop read the table, row k at t = k h


def test_c_and_python_loops_agree_on_a_file_reference(tmp_path):
    scen = scenario.load(_samples_arm2pm(tmp_path)).replace(log_every=1, horizon=0.05)
    a = simulate.simulate(scen, "proposed", 2, backend="c")
    b = simulate.simulate(scen, "proposed", 2, backend="python")
    np.testing.assert_array_equal(a.qd, b.qd)
    np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-11)
    np.testing.assert_allclose(a.tau, b.tau, rtol=1e-9, atol=1e-8)


def test_the_sensing_loops_follow_a_file_reference(tmp_path):
    """With a drive's sensing (SPEC §13): the C and Python loops read the same table and agree,
    and qd is the function the samples were taken from."""
    scen = scenario.load(_samples_arm2pm(tmp_path), ["sensing.preset=drive", "actuator.resolution=0.0"])
    scen = scen.replace(log_every=1, horizon=0.05)
    prob = simulate.problem(scen, "proposed", 2)
    c, py = simulate.run_c(prob), simulate.run_python(prob)
    a, b = simulate.to_trajectory(prob, c, 2), simulate.to_trajectory(prob, py, 2)
    np.testing.assert_array_equal(a.qd, b.qd)
    np.testing.assert_allclose(a.qd, _truth(a.t)[0], rtol=0, atol=1e-8)
    assert np.any(a.qm != a.q)                                # the encoder was in the loop
    np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-11)
    np.testing.assert_allclose(a.tau_cmd, b.tau_cmd, rtol=1e-9, atol=1e-8)


def test_pil_follows_a_file_reference(tmp_path):
    """`ftsmc pil`'s host loop sends the table's rows: the firmware's qd is the sampled function,
    and its joint trajectory is the simulate C loop's."""
    from ftsmc.runtime.bench import firmware as fb
    from ftsmc.runtime.pil.report import EQUAL_Q
    if fb.missing_tools():
        pytest.skip(f"firmware tools missing: {', '.join(fb.missing_tools())}")
    path = _samples_arm2pm(tmp_path)
    out = tmp_path / "pil"
    assert cli.main(["pil", "--scenario", str(path), "--set", "horizon=0.2", "--precision", "double",
                     "--core", "m7", "--no-figures", "--out", str(out)]) == 0
    log = np.genfromtxt(out / "trajectory.csv", delimiter=",", names=True)
    qd = np.column_stack([log["qd1"], log["qd2"]])
    np.testing.assert_allclose(qd, _truth(log["t"])[0], rtol=0, atol=1e-8)
    prob = simulate.problem(scenario.load(path, ["horizon=0.2", "log_every=1"]), "proposed", 1)
    ref = simulate.to_trajectory(prob, simulate.run_c(prob), 1)
    np.testing.assert_array_equal(qd, ref.qd)
    assert np.abs(np.column_stack([log["q1"], log["q2"]]) - ref.q).max() <= EQUAL_Q


def test_cases_keep_their_errors_from_the_new_reference(tmp_path):
    base = scenario.load()
    scen = scenario.load(_samples_arm2pm(tmp_path))
    (q0, dq0), (n0, nd0) = base.reference.at0(), scen.reference.at0()
    for b, c in zip(base.cases, scen.cases):
        np.testing.assert_allclose(np.subtract(c.q0, n0), np.subtract(b.q0, q0), atol=1e-15)
        np.testing.assert_allclose(np.subtract(c.dq0, nd0), np.subtract(b.dq0, dq0), atol=1e-15)


def test_waypoints_within_limits_on_the_log_and_reached_at_their_times(tmp_path):
    scen = scenario.load(_waypoints(tmp_path), robot="ur5").replace(log_every=1)
    ref = scen.reference
    tr = simulate.simulate(scen, "proposed", 1)
    h, vmax = scen.h, np.asarray(scen.robot.limits["velocity"])
    # forward differences of the logged qd are means of qd' over a period (so bounded like it), and so on
    v = np.diff(tr.qd, axis=0) / h
    a = np.diff(tr.dqd, axis=0) / h
    j = np.diff(a, axis=0) / h
    assert np.all(np.abs(tr.dqd) <= vmax * (1 + 1e-9)) and np.all(np.abs(v) <= vmax * (1 + 1e-9))
    assert np.all(np.abs(a) <= np.asarray(ACC) * (1 + 1e-6) + 1e-9)
    assert np.all(np.abs(j) <= JERK * (1 + 1e-6) + 1e-6)
    assert max(np.max(np.abs(v) / vmax), np.max(np.abs(a) / ACC)) > 0.99     # time-optimal: some limit is reached
    for tk, wp in zip(ref.times, WAYPOINTS):
        q, dq, ddq = (x[0] for x in ref.evaluate([tk]))
        np.testing.assert_allclose(q, wp, rtol=0, atol=1e-12)
        np.testing.assert_allclose(np.r_[dq, ddq], 0.0, rtol=0, atol=1e-12)
        k = int(round(tk / h))                              # the logged sample nearest t_k: at rest there
        assert np.max(np.abs(tr.qd[k] - wp)) <= 0.5 * max(ACC) * (h / 2) ** 2 + 1e-12
    assert ref.end == pytest.approx(ref.times[-1] + 1.0)


def test_a_long_single_joint_move_takes_the_closed_form_time(tmp_path):
    """Rest to rest over d with v, a and j all reached: T = d / v + v / a + a / j (one joint moves)."""
    d = 5.0
    rows = [[0.0, -1.2, 1.4, -1.6, -1.5, 0.0], [d, -1.2, 1.4, -1.6, -1.5, 0.0]]
    scen = scenario.load(_waypoints(tmp_path, rows, horizon=1.0, hold=0.0), robot="ur5")
    v, a, j = 3.15, ACC[0], JERK
    assert scen.reference.times[1] == pytest.approx(d / v + v / a + a / j, rel=1e-9)


# --- refusals: one line, exit 2 -----------------------------------------------------------------
def _refused(capsys, scen_file, needle, robot="ur5", *more):
    if not scen_file.exists():
        scen_file.write_text("")
    rc = cli.main(["simulate", "--robot", robot, "--scenario", str(scen_file), "--no-figures",
                   "--out", str(scen_file.parent / "out"), *more])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert all(x in err for x in ([needle] if isinstance(needle, str) else needle)), err
    assert not (scen_file.parent / "out").exists()


def test_refuses_a_waypoint_outside_the_joint_limits(tmp_path, capsys):
    rows = [WAYPOINTS[0], [0.0, -1.2, 3.3, -1.6, -1.5, 0.0]]
    _refused(capsys, _waypoints(tmp_path, rows), "joint elbow_joint = 3.3 is outside its limits")


def test_refuses_sample_times_that_do_not_increase(tmp_path, capsys):
    _csv(tmp_path / "s.csv", ["t", "joint1", "joint2"], [[0, 0, 0], [0.5, 0.1, 0], [0.5, 0.2, 0], [1, 0.3, 0]])
    _refused(capsys, _toml(tmp_path / "s.toml", 'horizon = 0.5\n[reference]\nsamples = "s.csv"\n'),
             "t does not increase at row 4", "arm2pm")


def test_refuses_samples_whose_velocity_exceeds_a_urdf_limit(tmp_path, capsys):
    t = np.linspace(0, 1, 11)
    rows = np.column_stack([t] + [w + 4.0 * t * (k == 0) for k, w in enumerate(WAYPOINTS[0])])
    _csv(tmp_path / "s.csv", ["t"] + UR5, rows)
    _refused(capsys, _toml(tmp_path / "s.toml", 'horizon = 0.5\n[reference]\nsamples = "s.csv"\n'),
             ("joint shoulder_pan_joint's velocity reaches 4 at t = ", "s, over its URDF limit 3.15"))


def test_refuses_a_waypoint_velocity_over_the_urdf_limit(tmp_path, capsys):
    f = _waypoints(tmp_path)
    f.write_text(f.read_text() + "velocity = 4.0\n")
    _refused(capsys, f, "reference.velocity[0] = 4 exceeds joint shoulder_pan_joint's URDF velocity limit 3.15")


@pytest.mark.parametrize("cell,needle", [("nan", "column joint2 is nan (a finite number needed)"),
                                         ("x", "column joint2: 'x' is not a number")])
def test_refuses_nan_and_text(tmp_path, capsys, cell, needle):
    (tmp_path / "s.csv").write_text(f"t,joint1,joint2\n0,0,0\n0.5,0.1,{cell}\n1,0.2,0\n")
    _refused(capsys, _toml(tmp_path / "s.toml", 'horizon = 0.5\n[reference]\nsamples = "s.csv"\n'), needle, "arm2pm")


@pytest.mark.parametrize("header,needle", [("t,joint1", "column 'joint2' is missing"), ("t,joint1,joint2,q3", "extra column 'q3'"),
                                           ("joint1,joint2", "column 't' is missing")])
def test_refuses_a_column_missing_or_extra(tmp_path, capsys, header, needle):
    k = header.count(",") + 1
    (tmp_path / "s.csv").write_text(header + "\n" + "".join(",".join([str(r)] * k) + "\n" for r in (0, 1)))
    _refused(capsys, _toml(tmp_path / "s.toml", 'horizon = 0.5\n[reference]\nsamples = "s.csv"\n'), needle, "arm2pm")


def test_refuses_a_horizon_beyond_the_trajectory(tmp_path, capsys):
    f = _samples_arm2pm(tmp_path)
    f.write_text(f.read_text().replace("horizon = 2.5", "horizon = 3.5"))
    _refused(capsys, f, "beyond the end of the reference (reference.samples ends at 3 s); set horizon <= 3", "arm2pm")


def test_refuses_an_edited_file_by_its_sha256(tmp_path, capsys):
    f = _samples_arm2pm(tmp_path)
    sha = reference.sha256_of(tmp_path / "s.csv")
    f.write_text(f.read_text() + f'sha256 = "{sha}"\n')
    assert scenario.load(f).reference.sha256 == sha
    csv = tmp_path / "s.csv"
    csv.write_text(csv.read_text().replace("\n1.0,", "\n1.0000001,", 1))
    _refused(capsys, f, "the file was edited since it was recorded", "arm2pm")


def test_refuses_waypoints_without_stated_limits_and_sines_beside_a_file(tmp_path, capsys):
    _csv(tmp_path / "w.csv", ["joint1", "joint2"], [[0, 0], [1, 1]])
    _refused(capsys, _toml(tmp_path / "w.toml", '[reference]\nwaypoints = "w.csv"\nacceleration = 1\njerk = 1\n'),
             "reference.velocity is required", "arm2pm")
    _refused(capsys, _toml(tmp_path / "x.toml", '[reference]\nwaypoints = "w.csv"\nvelocity = 1\njerk = 1\n'),
             "reference.acceleration is required", "arm2pm")
    ok = scenario.load(_toml(tmp_path / "y.toml", 'horizon = 2.0\n[reference]\nwaypoints = "w.csv"\n'
                             'velocity = 1\nacceleration = 2\njerk = 5\nhold = 1\n'))
    assert math.isclose(ok.reference.times[1], 1 / 1 + 1 / 2 + 2 / 5)
    with pytest.raises(scenario.ScenarioError, match="takes no sines"):
        scenario.load(overrides=["reference.waypoints=w.csv", "reference.offset=[0, 0]"])


# --- a robot folder keeps a copy of the file ---------------------------------------------------
def test_a_robot_folder_keeps_the_file_pinned_and_every_command_follows_it(own_arm, tmp_path, capsys):
    import json
    (tmp_path / "own.urdf").write_text((own_arm[0] / "own_arm" / "own_arm.urdf").read_text())
    _csv(tmp_path / "wp.csv", ["yaw", "pitch", "slide"], [[0.0, 0.3, 0.15], [0.8, -0.4, 0.2], [-0.5, 0.6, 0.1]])
    folder = tmp_path / "arm"
    rc = cli.main(["new", str(folder), "--urdf", str(tmp_path / "own.urdf"), "--no-tune", "--set",
                   f"reference.waypoints={tmp_path / 'wp.csv'}", "--set", "reference.acceleration=3",
                   "--set", "reference.jerk=20", "--set", "reference.hold=0.5"])
    assert rc == 0, capsys.readouterr().err
    copy = folder / "reference-waypoints.csv"
    assert copy.read_bytes() == (tmp_path / "wp.csv").read_bytes()
    marker = json.loads((folder / ".ftsmc-robot").read_text())
    assert marker["files"]["reference-waypoints.csv"] == reference.sha256_of(copy)
    scen = scenario.load(robot=folder)
    assert scen.reference.path == str(copy.absolute()) and scen.reference.sha256 == reference.sha256_of(copy)
    assert scen.horizon == pytest.approx(scen.reference.end, abs=1e-5)
    q_start = np.asarray(scen.reference.points[0])
    assert all(0.04 < np.max(np.abs(np.subtract(c.q0, q_start))) <= 0.2 + 1e-12 for c in scen.cases)
    out = tmp_path / "run"
    assert cli.main(["simulate", "--robot", str(folder), "--no-figures", "--out", str(out), "--set", "horizon=1.0"]) == 0
    rec = json.loads((out / "reference.json").read_text())
    assert rec["times"] == list(scen.reference.times) and rec["sha256"] == scen.reference.sha256
    capsys.readouterr()
    copy.write_text(copy.read_text().replace("0.8", "0.81"))           # an edited copy is caught
    _refused(capsys, tmp_path / "none.toml", "the file was edited since it was recorded", str(folder))
    rc = cli.main(["new", str(folder), "--urdf", str(tmp_path / "own.urdf"), "--no-tune"])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "the copy of the reference was edited" in err, err


def test_a_campaign_and_the_export_example_start_from_the_file_reference(tmp_path):
    from ftsmc.runtime import export
    from ftsmc.runtime.campaign import spec
    _samples_arm2pm(tmp_path)
    (tmp_path / "c.toml").write_text('name = "c"\nscenario = "s.toml"\nseed = 1\nsamples = 1\n'
                                     '[initial]\nc = 0.1\ncv = 0.2\ndirection = [1.0, 0.0]\n')
    scen, _ = spec.load(tmp_path / "c.toml").scenario_for(0)
    q, dq, ddq = (x[0] for x in _truth(np.array([0.0])))
    np.testing.assert_allclose(scen.cases[0].q0, q + [0.1, 0.0], atol=1e-12)
    np.testing.assert_allclose(scen.cases[0].dq0, dq + [0.2, 0.0], atol=1e-6)        # the spline's q'(0)
    ex = export.example_values(scen, "double")
    got = [np.array([float(v.rstrip("f")) for v in ex[k].split(", ")]) for k in ("EXAMPLE_QD", "EXAMPLE_DQD", "EXAMPLE_DDQD")]
    for g, w in zip(got, scen.reference.start()):
        np.testing.assert_allclose(g, w, rtol=1e-15, atol=0)
    np.testing.assert_allclose(got[0], q, atol=1e-15)
