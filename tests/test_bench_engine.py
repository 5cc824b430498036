"""scripts/bench_engine.py runs without an optional yardstick: the missing one is skipped with one line."""
import sys

from tests.conftest import load_script


def test_a_missing_yardstick_is_skipped_and_the_rest_runs(monkeypatch, capsys):
    for name in ("skimage", "pyransac3d"):  # not importable (both are in the bench extra only)
        monkeypatch.setitem(sys.modules, name, None)
    bench = load_script("bench_engine")
    assert bench.main(["--tasks", "line", "plane", "--sizes", "300", "--repeats", "1"]) == 0
    out = capsys.readouterr().out.splitlines()
    for name in ("skimage", "pyransac3d"):
        assert len([line for line in out if name in line and "skipped" in line]) == 1, out
    rows = [line.split() for line in out if line.startswith(("line ", "plane "))]
    assert {(r[0], r[3]) for r in rows} == {("line", "ours"), ("plane", "ours")}, out
