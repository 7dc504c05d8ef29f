"""Hostile URDFs and derive-all outputs (issue 18, rows 1-7, 14, 16): names that collide, numbers that
are not numbers, model names CasADi refuses, user files beside generated ones, tampered URDF copies.

Every refusal is one line on stderr with exit code 2, naming the element and the attribute; every
accepted oddity (dashes, dots, non-ASCII in names, non-unit axes) gives Pinocchio's dynamics.
"""
import json
import os
import subprocess
import sys
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from ftsmc.runtime import build

CMD = [sys.executable, "-m", "ftsmc.derive.cli"]
LINK = ('<link name="{n}"><inertial><origin xyz="0.1 0.02 0"/><mass value="{m}"/>'
        '<inertia ixx="0.02" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="0.04"/></inertial></link>')


def derive(*args):
    return subprocess.run([*CMD, "--quiet", *args], capture_output=True, text=True, timeout=600)


def joint(name, parent, child, axis="0 0 1", origin='xyz="0 0 0.2" rpy="0.3 0 0"', kind="revolute",
          limit='<limit effort="5" velocity="2" lower="-2" upper="2"/>', extra=""):
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin {origin}/><axis xyz="{axis}"/>{limit}{extra}</joint>')


def robot(joints, links=("base", "l1", "l2"), name="m", masses=(1.0, 1.5, 0.7)):
    body = "".join(LINK.format(n=n, m=m) for n, m in zip(links, masses))
    return f'<?xml version="1.0"?><robot name="{name}">{body}{"".join(joints)}</robot>'


def two_joints(j1="j1", j2="j2", l1="l1", l2="l2", **kw):
    return robot([joint(j1, "base", l1, axis="1 0 0"), joint(j2, l1, l2, **kw)], links=("base", l1, l2))


def one_line(r, needle):
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr, r.stderr
    assert needle in r.stderr, r.stderr


# --- rows 1 and 2: names -----------------------------------------------------------------------
@pytest.mark.parametrize("j1, j2, l1, l2, needle", [
    ("a-b", "a_b", "l1", "l2", "Fc.a-b (joint a-b) and Fc.a_b (joint a_b) map to the same C identifier Fc_a_b"),
    ("α", "β", "l1", "l2", "map to the same C identifier Fc__"),
    ("j1", "j1", "l1", "l2", "joint j1 is defined twice"),
    ("j1", "j2", "l-1", "l_1", "entries l-1.m (link l-1) and l_1.m (link l_1) map to the same C identifier"),
    ("j0", "m", "Fc", "l2", "entries Fc.m (link Fc) and Fc.m (joint m) are the same name"),
])
def test_colliding_or_duplicate_names_are_refused(tmp_path, j1, j2, l1, l2, needle):
    (tmp_path / "r.urdf").write_text(two_joints(j1, j2, l1, l2))
    one_line(derive("--urdf", str(tmp_path / "r.urdf"), "--controllers", "--out", str(tmp_path / "g")), needle)
    assert not (tmp_path / "g").exists()


def test_duplicate_link_is_refused(tmp_path):
    text = robot([joint("j1", "base", "l1")], links=("base", "l1", "l1"))
    (tmp_path / "r.urdf").write_text(text)
    one_line(derive("--urdf", str(tmp_path / "r.urdf"), "--out", str(tmp_path / "g")), "link l1 is defined twice")


def test_unusual_but_distinct_names_give_pinocchios_dynamics(tmp_path):
    """Dashes, dots and non-ASCII in joint and link names (distinct C identifiers): every joint
    moves the dynamics as Pinocchio says; a non-unit axis is normalised (with a note)."""
    pin = pytest.importorskip("pinocchio")
    text = robot([joint("a-b", "base", "l.1", axis="2 0 0"), joint("a.c", "l.1", "lé2", axis="0 0.5 0.5")],
                 links=("base", "l.1", "lé2"))
    (tmp_path / "r.urdf").write_text(text)
    r = subprocess.run([*CMD, "--urdf", str(tmp_path / "r.urdf"), "--name", "m", "--out", str(tmp_path / "g")],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert "joint a-b: axis of length 2 normalised" in r.stderr and "link base of the fixed base" in r.stderr
    man = json.loads((tmp_path / "g" / "manifest.json").read_text())
    assert man["models"]["m"]["joints"] == ["a-b", "a.c"]
    load = lambda k: ca.Function.load(str(tmp_path / "g" / man["functions"][f"m_dynamics_{k}"]["files"]["casadi"]["path"]))
    G, N = load("gravity"), load("mass")
    p = [d for d in next(p for p in man["functions"]["m_dynamics_mass"]["inputs"] if p["name"] == "p_arm")["defaults"]]
    model = pin.buildModelFromUrdf(str(tmp_path / "r.urdf"))
    model.gravity.linear[:] = [0, 0, -9.81]
    data = model.createData()
    for q in ([0.3, 1.1], [0.9, 1.1], [-0.4, 0.2]):
        q = np.array(q)
        np.testing.assert_allclose(np.ravel(G(q, p).full()), pin.computeGeneralizedGravity(model, data, q), atol=1e-10)
        np.testing.assert_allclose(N(q, p).full(), pin.crba(model, data, q), atol=1e-10)
    g1, g2 = (np.ravel(G(np.array(q), p).full()) for q in ([0.3, 1.1], [0.9, 1.1]))
    assert np.abs(g1 - g2).max() > 1e-3                     # G depends on q1 (it did not when names collided)


# --- rows 3 and 5: numbers ---------------------------------------------------------------------
BAD_NUMBERS = {
    "axis zero": ({"axis": "0 0 0"}, 'joint j2: <axis xyz="0 0 0"> has length 0'),
    "axis nan": ({"axis": "nan 0 0"}, 'joint j2: <axis xyz="nan 0 0"> must be finite'),
    "axis denormal": ({"axis": "0 1e-320 0"}, "joint j2: <axis xyz=\"0 1e-320 0\"> has length"),
    "axis two values": ({"axis": "1 1"}, 'joint j2: <axis xyz="1 1"> must be 3 numbers'),
    "origin nan": ({"origin": 'xyz="nan 0 0"'}, 'joint j2: <origin xyz="nan 0 0"> must be finite'),
    "origin inf rpy": ({"origin": 'rpy="0 inf 0"'}, 'joint j2: <origin rpy="0 inf 0"> must be finite'),
    "damping nan": ({"extra": '<dynamics damping="nan"/>'}, 'joint j2: <dynamics damping="nan"> must be finite'),
    "friction inf": ({"extra": '<dynamics friction="inf"/>'}, 'joint j2: <dynamics friction="inf"> must be finite'),
    "damping negative": ({"extra": '<dynamics damping="-0.1"/>'}, 'joint j2: <dynamics damping="-0.1"> must be >= 0'),
    "effort nan": ({"limit": '<limit effort="nan" velocity="1" lower="-1" upper="1"/>'}, 'joint j2: <limit effort="nan"> must be finite'),
    "effort zero": ({"limit": '<limit effort="0" velocity="1" lower="-1" upper="1"/>'}, 'joint j2: <limit effort="0"> must be > 0'),
    "effort negative": ({"limit": '<limit effort="-3" velocity="1" lower="-1" upper="1"/>'}, "must be > 0"),
    "lower above upper": ({"limit": '<limit effort="1" velocity="1" lower="1" upper="-1"/>'}, "lower must be <= upper"),
}


@pytest.mark.parametrize("case", BAD_NUMBERS)
def test_bad_numbers_name_element_and_attribute(tmp_path, case):
    kw, needle = BAD_NUMBERS[case]
    (tmp_path / "r.urdf").write_text(two_joints(**kw))
    one_line(derive("--urdf", str(tmp_path / "r.urdf"), "--out", str(tmp_path / "g")), needle)
    assert not (tmp_path / "g").exists()


@pytest.mark.parametrize("link, needle", [
    ('<link name="l2"><inertial><mass value="1e200"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>',
     "link l2: <mass value> must be at most 1e+06 in magnitude"),
    ('<link name="l2"><inertial><origin xyz="1e200 0 0"/><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>',
     "link l2 <inertial>: <origin xyz> must be at most"),
    ('<link name="l2"><inertial><mass value="nan"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>',
     'link l2: <mass value="nan"> must be finite'),
    ('<link name="l2"><inertial><mass value="1"/><inertia ixx="inf" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>',
     'link l2: <inertia ixx="inf"> must be finite'),
])
def test_bad_inertial_values_are_refused(tmp_path, link, needle):
    text = two_joints().replace(LINK.format(n="l2", m=0.7), link)
    (tmp_path / "r.urdf").write_text(text)
    one_line(derive("--urdf", str(tmp_path / "r.urdf"), "--out", str(tmp_path / "g")), needle)


def test_lock_value_must_be_finite(tmp_path):
    (tmp_path / "r.urdf").write_text(two_joints())
    one_line(derive("--urdf", str(tmp_path / "r.urdf"), "--lock", "j2=nan", "--out", str(tmp_path / "g")),
             "--lock j2=nan: the value must be finite")


def test_manifest_is_valid_json_without_nan(tmp_path):
    """What derive-all accepts it writes as strict JSON (no NaN/Infinity tokens)."""
    (tmp_path / "r.urdf").write_text(two_joints(extra='<dynamics damping="0.2" friction="0.1"/>'))
    assert derive("--urdf", str(tmp_path / "r.urdf"), "--controllers", "--out", str(tmp_path / "g")).returncode == 0
    json.loads((tmp_path / "g" / "manifest.json").read_text(),
               parse_constant=lambda c: pytest.fail(f"manifest holds {c}"))


@pytest.mark.parametrize("text, needle", [
    ('<?xml version="1.0"?><robot name="m"><link name="base"/><link name="&x;"/></robot>', "Entity 'x' not defined"),
    ('<?xml version="1.0"?><robot name="m"><link name="base"/>' + LINK.format(n="l1", m=1) +
     '<joint name="j1" type="revolute"><parent link="&p;"/><child link="l1"/></joint></robot>', "Entity 'p' not defined"),
    ('<?xml version="1.0"?><robot name="m"><link name="base"/><joint name="j1" type="fixed"><child link="base"/></joint></robot>',
     "joint j1: <parent link=...> is missing"),
    ('<?xml version="1.0"?><model name="m"><link name="base"/></model>', "the root element is <model>, not <robot>"),
])
def test_xml_problems_are_named(tmp_path, text, needle):
    (tmp_path / "r.urdf").write_text(text)
    one_line(derive("--urdf", str(tmp_path / "r.urdf"), "--out", str(tmp_path / "g")), needle)


# --- row 4: model names ------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["_x", "a__b", "x_", "_", "9a", "a-b"])
def test_names_casadi_refuses_are_one_line(tmp_path, name):
    (tmp_path / "r.urdf").write_text(two_joints())
    one_line(derive("--urdf", str(tmp_path / "r.urdf"), "--name", name, "--out", str(tmp_path / "g")),
             f"--name {name!r}: must be a C identifier")


@pytest.mark.parametrize("robot_name, derived", [("my--robot", "my_robot"), ("_", "robot"), ("3dof", "robot_3dof")])
def test_robot_names_become_valid_model_names(tmp_path, robot_name, derived):
    (tmp_path / "r.urdf").write_text(two_joints().replace('robot name="m"', f'robot name="{robot_name}"'))
    r = derive("--urdf", str(tmp_path / "r.urdf"), "--out", str(tmp_path / "g"))
    assert r.returncode == 0, r.stderr
    assert list(json.loads((tmp_path / "g" / "manifest.json").read_text())["models"]) == [derived]


# --- rows 6 and 7: derive-all writes only what it owns ---------------------------------------
def test_user_files_beside_generated_ones_are_kept(tmp_path):
    (tmp_path / "ok.urdf").write_text(two_joints())
    out = tmp_path / "del"
    assert derive("--urdf", str(tmp_path / "ok.urdf"), "--name", "ok", "--out", str(out)).returncode == 0
    (out / "ok" / "notes.txt").write_text("mine\n")
    (out / "other").mkdir()
    (out / "other" / "important.txt").write_text("mine too\n")
    assert derive("--urdf", str(tmp_path / "ok.urdf"), "--name", "ok", "--out", str(out)).returncode == 0
    assert (out / "ok" / "notes.txt").read_text() == "mine\n"
    r = derive("--urdf", str(tmp_path / "ok.urdf"), "--name", "other", "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert (out / "ok" / "notes.txt").read_text() == "mine\n" and (out / "other" / "important.txt").read_text() == "mine too\n"
    assert sorted(p.name for p in (out / "ok").iterdir()) == ["notes.txt"]      # ours removed, the user's kept
    assert (out / "other" / "other_dynamics_mass.c").is_file()


def test_a_user_file_in_the_way_is_not_overwritten(tmp_path):
    (tmp_path / "ok.urdf").write_text(two_joints())
    out = tmp_path / "g"
    assert derive("--urdf", str(tmp_path / "ok.urdf"), "--name", "ok", "--out", str(out)).returncode == 0
    (out / "two").mkdir()
    (out / "two" / "two_dynamics_mass.c").write_text("/* my own */\n")
    one_line(derive("--urdf", str(tmp_path / "ok.urdf"), "--name", "two", "--out", str(out)),
             "two/two_dynamics_mass.c exists and was not written by derive-all")
    assert (out / "two" / "two_dynamics_mass.c").read_text() == "/* my own */\n"
    assert "ok" in json.loads((out / "manifest.json").read_text())["models"]


def test_partial_set_guard_holds_for_the_package_folder_by_any_path(tmp_path):
    (tmp_path / "ok.urdf").write_text(two_joints())
    gen = build.generated_dir()
    before = (gen / "manifest.json").read_bytes()
    (tmp_path / "link").symlink_to(gen)
    for path in (str(gen), str(gen) + "/../" + gen.name, str(tmp_path / "link")):
        one_line(derive("--urdf", str(tmp_path / "ok.urdf"), "--name", "ok", "--out", path),
                 "is not the default model set")
    assert (gen / "manifest.json").read_bytes() == before


# --- row 14: the URDF copy is checked like the C ------------------------------------------------
def test_tampered_urdf_copy_is_refused(package_copy, capsys):
    pytest.importorskip("mujoco")
    urdf = package_copy / "robots" / "ur5" / "ur5" / "ur5.urdf"
    urdf.write_text(urdf.read_text().replace("</robot>", "<!-- edited --></robot>"))
    from ftsmc.runtime.cli import main
    rc = main(["simulate", "--robot", "ur5", "--plant", "mujoco", "--set", "horizon=0.01", "--no-figures",
               "--out", str(package_copy / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and not (package_copy / "o").exists(), err
    assert "ur5.urdf does not match its sha256 in manifest.json" in err and err.count("\n") == 1, err


def test_urdf_copy_hash_is_in_the_manifest():
    man = build.manifest()
    for model, entry in man["models"].items():
        if entry["source"] == "urdf":
            import hashlib
            data = (build.generated_dir() / entry["urdf"]).read_bytes()      # the package view: relative to generated/
            assert entry["urdf_sha256"] == hashlib.sha256(data).hexdigest(), model
