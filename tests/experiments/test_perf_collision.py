"""The collision benchmark runs end to end on tiny sizes and reports every path (no timing
is asserted: only that each checker was measured against FclWorld, the two agreed on every
segment, and OMPL really called our validator)."""

from __future__ import annotations

import pytest

from experiments.perf.collision import main


@pytest.mark.integration
def test_bench_reports_every_path(capsys) -> None:
    argv = [
        "-n",
        "300",
        "--n-fcl",
        "40",
        "--n-scalar",
        "60",
        "--iterations",
        "40",
        "--small-calls",
        "5",
        "--repeats",
        "1",
        "--no-compile-cost",
    ]
    assert main(argv) == 0
    out = capsys.readouterr().out
    for label in (
        "kernel batch",
        "kernel one from Python",
        "kernel in njit loop",
        "FclWorld",
        "si.checkMotion",
        "RRT*",
        "small batches",
        "N =  32",
        "kernel / FclWorld batch",
    ):
        assert label in out, label
    assert "16 poles" in out and "x     1.0 FclWorld" in out
    assert "old" not in out and "git" not in out
    assert out.count("kernel and FclWorld agree on 40 of 40 segments") == 4
