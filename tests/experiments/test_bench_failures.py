"""A planner that kills its worker, hangs or raises gives a failed row; the others complete.
And a sweep interrupted with SIGINT and resumed has every run exactly once."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from experiments.cli import main
from experiments.tracks import default_track_path

TRACK = default_track_path()
PLUGIN = "tests.experiments.plugin_planners"
ROOT = Path(__file__).resolve().parents[2]


def config(tmp_path: Path, planners: list[str], seeds, extra: str = "") -> Path:
    blocks = "\n".join(f'[[planners]]\nname = "{p}"\n' for p in planners)
    text = (
        f'[bench]\ntracks = ["{TRACK}"]\nseeds = {seeds}\niterations = 60\n'
        f'plugins = ["{PLUGIN}"]\n{extra}\n{blocks}'
    )
    path = tmp_path / "sweep.toml"
    path.write_text(text)
    return path


@pytest.mark.skipif(not os.path.isdir("/proc/self/task"), reason="needs Linux /proc")
def test_runs_fork_from_a_single_threaded_server(tmp_path):
    """A thread in the server (pandas starts one on import) is a lock that may never be
    released in a forked child: OMPL's PRM*, which plans in a thread of its own, hung."""
    from experiments.bench.isolation import forkserver_context
    from tests.experiments.forkserver_probe import write_thread_count

    path = tmp_path / "threads"
    p = forkserver_context().Process(target=write_thread_count, args=(str(path),))
    p.start()
    p.join(60)
    assert p.exitcode == 0 and path.read_text() == "1"


def test_exit_codes_are_exact_when_threads_run_processes_side_by_side():
    """Each executor thread starts and waits for its own runs. multiprocessing polls every
    child on start(), so a status could be read by the wrong thread and the right one met EOF:
    a finished run, or an abort, recorded as 'exit code 255'. Before the fix this setting
    gave 2 to 13 wrong codes in 600 to 800 runs (4 threads stretch the race window)."""
    import threading

    from experiments.bench.isolation import (
        close_process,
        forkserver_context,
        start_process,
        wait_process,
    )
    from tests.experiments.forkserver_probe import end_with

    ctx = forkserver_context()
    wrong: list[tuple[int, int | None]] = []

    def run_many(n: int) -> None:
        for i in range(n):
            want = (0, 3, -6)[i % 3]
            p = ctx.Process(target=end_with, args=(want,))
            start_process(p)
            got = wait_process(p, 60)
            close_process(p)
            if got != want:
                wrong.append((want, got))

    threads = [threading.Thread(target=run_many, args=(200,)) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not wrong, f"{len(wrong)} of 800 exit codes wrong: {wrong[:5]}"


def test_crash_hang_and_exception_become_failed_rows(tmp_path):
    cfg = config(tmp_path, ["ompl-prmstar", "test-abort", "test-hang", "test-raise"], [0, 1])
    out = tmp_path / "out"
    rc = main(
        [
            "bench",
            str(cfg),
            "--out",
            str(out),
            "--workers",
            "2",
            "--run-timeout",
            "8",
            "--no-progress",
        ]
    )
    assert rc == 0
    runs = pd.read_parquet(out / "runs.parquet").set_index("run_id")
    assert len(runs) == 8
    ok = runs[runs["planner"] == "ompl-prmstar"]
    assert (ok["status"] == "ok").all() and ok["solved"].all()
    for planner, reason in [
        ("test-abort", "crashed: killed by SIGABRT"),
        ("test-hang", "timeout: killed after 8 s"),
        ("test-raise", "exception: RuntimeError: planner blew up on purpose"),
    ]:
        bad = runs[runs["planner"] == planner]
        assert (bad["status"] == "failed").all(), bad["failure"]
        assert not bad["solved"].any()
        assert all(f.startswith(reason) for f in bad["failure"]), list(bad["failure"])
    legs = pd.read_parquet(out / "legs.parquet")
    assert set(legs["run_id"]) == set(ok.index)  # failed runs have no leg rows
    assert "test-abort__seed0" in (out / "report.md").read_text()
    con = sqlite3.connect(out / "ompl.db")  # crashed runs stay in Planner Arena's solved %
    rows = con.execute(
        "SELECT p.name, r.solved, r.crashed FROM runs r JOIN plannerConfigs p "
        "ON r.plannerid = p.id JOIN experiments e ON r.experimentid = e.id "
        "WHERE e.name LIKE '%.leg0.%'"
    ).fetchall()
    assert sorted(rows) == sorted(
        [("ompl-prmstar", 1, 0)] * 2
        + [("test-raise", 0, 1)] * 2
        + [("test-abort", 0, 1)] * 2
        + [("test-hang", 0, 1)] * 2
    )


def test_interrupted_sweep_resumes_with_every_run_exactly_once(tmp_path):
    seeds = list(range(8))
    cfg = config(tmp_path, ["test-slow"], seeds, extra="")
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    script = Path(sys.executable).parent / "gateplan"  # the installed console script
    launcher = [str(script)] if script.exists() else [sys.executable, "-m", "experiments.cli"]
    cmd = launcher + ["bench", str(cfg), "--out", str(out), "--workers", "2", "--no-progress"]
    # started with SIGINT ignored, as a non-interactive shell starts a background job: the
    # sweep must still stop cleanly on SIGINT
    proc = subprocess.Popen(
        cmd,
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN),
    )
    runs_d = out / "runs.d"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if runs_d.is_dir() and len(list(runs_d.glob("*.json"))) >= 2:
            break
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "resume with: gateplan bench" in err and "--resume" in err
    before = {p.name: p.read_bytes() for p in runs_d.glob("*.json")}
    assert 2 <= len(before) < len(seeds), "the sweep should stop part way"
    assert len(pd.read_parquet(out / "runs.parquet")) == len(before)  # consolidated on stop
    assert not any((out / ".work").iterdir())  # nothing half-written is left

    rc = subprocess.run(cmd + ["--resume"], cwd=ROOT, env=env, capture_output=True, text=True)
    assert rc.returncode == 0, rc.stderr
    runs = pd.read_parquet(out / "runs.parquet")
    assert sorted(runs["seed"]) == seeds and runs["run_id"].is_unique
    assert (runs["status"] == "ok").all(), runs[["run_id", "status", "failure"]].to_string()
    legs = pd.read_parquet(out / "legs.parquet")
    assert not legs.duplicated(["run_id", "leg"]).any()
    assert len(legs) == len(runs) * int(runs["legs"].iloc[0])
    for name, data in before.items():  # finished runs were not run again
        assert (runs_d / name).read_bytes() == data
