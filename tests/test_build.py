"""runtime.build: the shared-library cache follows the sources; a missing compiler is a clear error."""
import ctypes

import pytest

from ftsmc.runtime import build, scenario
from ftsmc.runtime.simulate import problem, run_c


def test_cache_reuses_and_rebuilds_on_change(tmp_path, monkeypatch):
    monkeypatch.setenv("FTSMC_CACHE", str(tmp_path / "cache"))
    src = tmp_path / "f.c"
    src.write_text("int answer(void) { return 41; }\n")
    first = build.build_shared([src], tag="t")
    assert build.build_shared([src], tag="t") == first          # same hash: reused
    assert ctypes.CDLL(str(first)).answer() == 41
    src.write_text("int answer(void) { return 42; }\n")
    second = build.build_shared([src], tag="t")
    assert second != first and ctypes.CDLL(str(second)).answer() == 42


def test_missing_compiler_is_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.setenv("CC", "no-such-cc")
    monkeypatch.setenv("FTSMC_CACHE", str(tmp_path / "empty"))
    with pytest.raises(build.BuildError, match="no C compiler found"):
        build.compiler()
    from ftsmc.runtime import simulate as sim
    sim._loop_lib.cache_clear()
    with pytest.raises(build.BuildError, match="no C compiler found"):
        run_c(problem(scenario.load(overrides=["horizon=0.01"])))
    sim._loop_lib.cache_clear()


def test_compile_error_is_reported(tmp_path, monkeypatch):
    monkeypatch.setenv("FTSMC_CACHE", str(tmp_path / "cache"))
    src = tmp_path / "bad.c"
    src.write_text("int broken(void) { return }\n")
    with pytest.raises(build.BuildError, match="compiling bad failed"):
        build.build_shared([src], tag="bad")
