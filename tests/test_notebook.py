"""The notebooks (jupytext Markdown) execute without errors and show their key outputs:
section4.md (the paper's Section IV) and own_robot.md (a URDF this project does not ship).

The kernel is the interpreter running the tests: a kernelspec pointing at ``sys.executable`` is
written into a temporary folder put first on JUPYTER_PATH, so no user-level setup (``ipykernel
install --user``) is needed and a stale user kernelspec cannot pick another Python.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

jupytext = pytest.importorskip("jupytext")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"
NOTEBOOK = NOTEBOOKS / "section4.md"
KERNEL = "ftsmc-test-python"


def execute(path: Path, tmp: Path, timeout: int = 300):
    """Run the notebook at ``path`` in a kernel of this interpreter; (notebook, figure folder)."""
    spec_dir = tmp / "jupyter" / "kernels" / KERNEL
    spec_dir.mkdir(parents=True)
    (spec_dir / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "ftsmc tests", "language": "python"}))
    figs = tmp / "figs"
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("JUPYTER_PATH", str(tmp / "jupyter"))
        mp.setenv("FTSMC_FIG_DIR", str(figs))
        mp.setenv("MPLBACKEND", "Agg")
        nb = jupytext.read(path)
        client = nbclient.NotebookClient(nb, kernel_name=KERNEL, timeout=timeout,
                                         resources={"metadata": {"path": str(tmp)}})
        client.execute()
    return nb, figs


@pytest.fixture(scope="module")
def executed(tmp_path_factory):
    return execute(NOTEBOOK, tmp_path_factory.mktemp("nb"))


def _text(cell) -> str:
    out = []
    for o in cell.get("outputs", []):
        if o.get("output_type") == "stream":
            out.append(o.get("text", ""))
        elif "data" in o:
            out.append(o["data"].get("text/plain", "") + o["data"].get("text/markdown", ""))
    return "".join(out)


def _no_errors(nb, cells: int):
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert len(code) >= cells
    for c in code:
        errors = [o for o in c.get("outputs", []) if o.get("output_type") == "error"]
        assert not errors, f"cell failed: {c.source[:80]!r}: {errors[0].get('ename')}: {errors[0].get('evalue')}"
        stderr = "".join(o.get("text", "") for o in c.get("outputs", []) if o.get("name") == "stderr")
        assert "Traceback" not in stderr


def test_no_cell_errors(executed):
    _no_errors(executed[0], 10)


def test_key_outputs(executed):
    nb, figs = executed
    text = "\n".join(_text(c) for c in nb.cells if c.cell_type == "code")
    assert "Table II (case 1)" in text
    for cid in ("proposed", "ftdo", "sto", "ndo", "nftsmc", "ftntsmc", "ntsmc"):
        assert f"| {cid} |" in text
    for metric in ("IAE", "ITAE", "ISV", "settling_time", "chattering"):
        assert metric in text
    assert "| claim | holds here | evidence |" in text
    images = sum("image/png" in o.get("data", {}) for c in nb.cells for o in c.get("outputs", []))
    assert images >= 20
    for name in ("fig03_position_tracking.png", "fig08b_adaptive_gain.png", "fig13_cases_control_torques.png",
                 "fig17_compare_control_torques.png", "fig18_compare_observer_errors.png",
                 "table2_compare_indices.png"):
        assert (figs / name).stat().st_size > 10_000, name


@pytest.mark.parametrize("name", ["section4.md", "own_robot.md"])
def test_notebook_is_jupytext_markdown(name):
    """The committed notebooks are the diff-friendly text form, with no stored outputs."""
    text = (NOTEBOOKS / name).read_text()
    assert text.startswith("---\njupyter:\n  jupytext:")
    assert '"outputs"' not in text


def test_own_robot_notebook_onboards_a_urdf(tmp_path):
    """own_robot.md: a Kinova Jaco from example-robot-data, folder, tuning, two plants, firmware."""
    pytest.importorskip("optuna")
    pytest.importorskip("mujoco")
    from importlib import metadata
    try:
        metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError:
        pytest.skip("needs example-robot-data (pip install -e '.[test]')")
    nb, figs = execute(NOTEBOOKS / "own_robot.md", tmp_path, timeout=900)
    _no_errors(nb, 6)
    text = "\n".join(_text(c) for c in nb.cells if c.cell_type == "code")
    assert "j2s6s200_joint_1" in text and "tuned gains: worst settling" in text
    import re
    gap = float(re.search(r"max \|q_generated - q_mujoco\| over 2 s: (\S+) rad", text).group(1))
    assert gap < 1e-6
    assert (figs / "jaco" / "tuning" / "proposed.json").is_file() and (figs / "jaco_fw" / "include" / "ftsmc.h").is_file()
