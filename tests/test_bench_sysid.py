"""benchmarks/bench_sysid.py (lwrsim beside mujoco.sysid) runs: its lwrsim side on
the real data, and a clear refusal where mujoco.sysid's dependencies are missing.
The sysid side itself takes minutes: a benchmark, not a test."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parent.parent / "benchmarks"


@pytest.fixture
def bench(monkeypatch):
    monkeypatch.syspath_prepend(str(BENCH))
    import bench_sysid

    return bench_sysid


def test_lwrsim_side_runs_and_prints_the_table(bench, capsys):
    assert bench.main(["--lwrsim-only", "--splits", "slow_fast"]) == 0
    out = capsys.readouterr().out
    assert "slow→1.5× |q̇|" in out and "| a priori | 0.932 | 0.890 |" in out
    row = next(line for line in out.splitlines() if line.startswith("| lwrsim (default"))
    cells = [float(c) for c in row.split("|")[2:-1]]
    # The default's held-out RMS on this split (docs/identification.md): A1 0.426, Σ RMS² 0.620.
    assert cells[0] == pytest.approx(0.426, abs=2e-3) and cells[8] == pytest.approx(0.620, abs=5e-3)


def test_missing_sysid_dependency_is_named(bench, monkeypatch, capsys):
    pytest.importorskip("mujoco", reason="the check runs after `import mujoco`")
    monkeypatch.setitem(sys.modules, "colorama", None)  # an import of it now fails
    with pytest.raises(bench.SysidUnavailable, match="colorama"):
        bench.import_sysid()
    assert bench.main(["--splits", "slow_fast"]) == 2
    err = capsys.readouterr().err
    assert "colorama" in err and "pip install '.[bench]'" in err and "--lwrsim-only" in err
