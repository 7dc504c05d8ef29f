"""The committed campaign results (results/campaigns/<name>/, quoted in RESULTS.md) are what the
code makes of them: summary.json and summary.md recomputed from the committed rows, RESULTS.md
quoting every table and verdict of summary.md verbatim, and sample rows re-simulated (to 1e-9: a
change to the loop, the metrics or the campaign's seeds makes them stale)."""
import json
from pathlib import Path

import numpy as np
import pytest

from ftsmc.runtime import files
from ftsmc.runtime.campaign import execute, spec, summary

pd = pytest.importorskip("pandas", reason="campaigns need pandas (pip install 'ftsmc[campaign]')")
pytest.importorskip("pyarrow", reason="campaigns need pyarrow (pip install 'ftsmc[campaign]')")

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results" / "campaigns"


def test_every_builtin_campaign_has_committed_results():
    assert sorted(p.name for p in RESULTS.iterdir() if p.is_dir()) == sorted(spec.BUILTIN)


@pytest.fixture(scope="module", params=spec.BUILTIN)
def committed(request):
    name = request.param
    folder = RESULTS / name
    camp = spec.load(name)
    rows = pd.read_parquet(folder / "runs.parquet")
    return name, folder, camp, rows


def test_rows_cover_the_campaign(committed):
    _, _, camp, rows = committed
    assert len(rows) == camp.n_runs * len(camp.controllers)
    for c in camp.controllers:
        assert sorted(rows[rows.controller == c].run) == list(range(camp.n_runs))


def test_summary_and_verdicts_recomputed_from_the_rows(committed):
    name, folder, camp, rows = committed
    s = summary.summarize(camp, rows)
    assert json.loads(files.json_text(s)) == json.loads((folder / "summary.json").read_text())
    text = summary.markdown(camp, s)
    assert text == (folder / "summary.md").read_text()
    quoted = (ROOT / "RESULTS.md").read_text()
    tables = [ln for ln in text.splitlines() if ln.startswith("|")]
    missing = [ln for ln in tables if ln not in quoted]
    assert not missing, f"RESULTS.md does not quote {name}'s summary.md: {missing[0]}"


def test_sample_rows_resimulated(committed):
    _, _, camp, rows = committed
    rng = np.random.default_rng(0)
    for c in (camp.controllers[0], camp.controllers[-1]):
        for i in rng.choice(camp.n_runs, 1, replace=False):
            old = rows[(rows.controller == c) & (rows.run == i)].iloc[0]
            new = pd.Series(execute.run_one(camp, c, int(i)))
            for k, v in new.items():
                if isinstance(v, float):                # libm may differ in the last bits elsewhere
                    assert np.isclose(old[k], v, rtol=1e-9, atol=1e-12, equal_nan=True), (c, i, k, old[k], v)
                else:
                    assert old[k] == v, (c, i, k)
