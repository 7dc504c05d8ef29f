"""Generated constants are the same bytes on every machine (SPEC §7; issue 27 row 10).

The shipped robots' constants (merged inertias, joint frames, tip pose) are computed again with
NumPy's BLAS and SIMD kernels switched to others, and from a URDF whose elements are written in
the opposite order (so fixed links are merged, and their inertias summed, in another order): every
value must be the committed manifest's, to the bit.
"""
import json
import os
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest

from ftsmc.derive.cli import model_json, shipped_folder
from ftsmc.derive.robots import SHIPPED, from_urdf, shipped, shipped_path

ROBOTS = sorted(SHIPPED)
# OpenBLAS's oldest x86-64 kernel (no AVX, no FMA) and NumPy without its run-time SIMD dispatch
OTHER_KERNELS = {"OPENBLAS_CORETYPE": "Prescott", "OPENBLAS_NUM_THREADS": "3",
                 "NPY_DISABLE_CPU_FEATURES": "AVX512F AVX512CD AVX512_SKX AVX2 FMA3 F16C AVX"}


def _constants(model) -> str:
    """Every number of the manifest entry, as exact text (repr), without the URDF's own hash."""
    entry = model_json(model, False)
    entry.pop("urdf_sha256", None)
    return json.dumps(entry, sort_keys=True, default=repr)


def _committed(name: str) -> dict:
    return json.loads((shipped_folder(name) / "manifest.json").read_text())["models"][name]


@pytest.mark.parametrize("name", ROBOTS)
def test_constants_are_the_committed_ones(name):
    entry = model_json(shipped(name), False)
    committed = _committed(name)
    for key in ("defaults", "chain", "tip_pose"):
        assert entry[key] == committed[key], key


def test_constants_do_not_depend_on_numpy_kernels():
    code = ("import json, sys\n"
            "from ftsmc.derive.robots import SHIPPED, shipped\n"
            "from tests.test_reproducible import _constants\n"
            "print(json.dumps({n: _constants(shipped(n)) for n in sorted(SHIPPED)}))\n")
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=root,
                       env={**os.environ, **OTHER_KERNELS}, timeout=300)
    assert r.returncode == 0, r.stderr
    other = json.loads(r.stdout.splitlines()[-1])
    for name in ROBOTS:
        assert other[name] == _constants(shipped(name)), name


@pytest.mark.parametrize("name", ROBOTS)
def test_constants_do_not_depend_on_the_order_of_elements(name, tmp_path):
    tree = ET.parse(shipped_path(name))
    root = tree.getroot()
    children = list(root)
    for el in children:
        root.remove(el)
    for el in reversed(children):
        root.append(el)
    path = tmp_path / f"{name}.urdf"
    tree.write(path)
    _, tip, lock = SHIPPED[name]
    assert _constants(from_urdf(path, name=name, tip=tip, lock=lock)) == _constants(shipped(name))
