"""How the sweep executor scales, and what process isolation costs: `python -m
experiments.perf.executor`.

Prints (as ratios against baselines measured in this same process, since the machine is shared):
- runs per minute of the local executor at 1 and 2 workers, and their ratio (target >= 1.7x);
- the per-run cost of a process of its own: an empty run (a process that starts and returns at
  once) and a real run's isolation overhead (elapsed in the parent minus the time the run took
  inside its process), for the forkserver (local executor) and a fresh interpreter (Dask path),
  each against the run's own time.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time

from experiments.bench.config import read_config
from experiments.bench.executors import run_local
from experiments.bench.isolation import (
    LiveProcesses,
    forkserver_context,
    run_in_forkserver,
    run_in_subprocess,
)
from experiments.bench.spec import enumerate_runs
from experiments.bench.worker import execute_run
from experiments.tracks import default_track_path


def noop() -> None:
    """The empty run: a process that starts and returns at once."""


def specs(runs: int, iterations: int, planners: list[str], timeout: float):
    text = (
        f'[bench]\ntracks = ["{default_track_path()}"]\nseeds = {runs}\niterations = {iterations}\n'
    )
    text += "".join(f'\n[[planners]]\nname = "{p}"\n' for p in planners)
    with tempfile.NamedTemporaryFile("w", suffix=".toml", delete=False) as f:
        f.write(text)
    try:
        return enumerate_runs(read_config(f.name), timeout)
    finally:
        os.unlink(f.name)


def empty_process_s(repeats: int, kind: str) -> float:
    ctx = forkserver_context()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        if kind == "forkserver":
            p = ctx.Process(target=noop)
            p.start()
            p.join()
        else:
            import subprocess

            subprocess.run([sys.executable, "-c", "import experiments.bench.worker"], check=True)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def sweep_rate(runs, workers: int, work: str) -> tuple[float, int, float]:
    """Runs per minute, failures, and the cores the runs actually got (their CPU s / wall s)."""
    done = []
    t0 = time.perf_counter()
    run_local(runs, done.append, workers, work, lambda rid: os.path.join(work, f"{rid}.log"))
    wall = time.perf_counter() - t0
    failed = sum(1 for r in done if r["run"]["status"] != "ok")
    cpu = sum(r["run"]["cpu_s"] for r in done if r["run"]["status"] == "ok")
    return 60.0 * len(done) / wall, failed, cpu / wall


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        allow_abbrev=False,
        prog="python -m experiments.perf.executor",
        description=__doc__.splitlines()[0],
    )
    ap.add_argument("--runs", type=int, default=6, help="seeds per planner (default 6)")
    ap.add_argument("--iterations", type=int, default=600, help="per leg (default 600)")
    ap.add_argument("--planners", default="ompl-rrtstar,biased-rrtstar")
    ap.add_argument("--repeats", type=int, default=5, help="empty-process repeats")
    ap.add_argument("--rounds", type=int, default=2, help="alternating 1/2-worker rounds")
    args = ap.parse_args(argv)
    runs = specs(args.runs, args.iterations, args.planners.split(","), 600.0)
    work = tempfile.mkdtemp(prefix="gateplan-bench-executor-")
    live = LiveProcesses()
    print(
        f"{len(runs)} runs: planners {args.planners}, {args.runs} seeds, "
        f"{args.iterations} iterations per leg, default track; load average "
        f"{os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs"
    )

    # the run itself, in this process (after one warm-up): the baseline for the overheads
    execute_run(runs[0])
    inproc = [execute_run(r)["run"]["worker_time_s"] for r in runs[:4]]
    run_s = statistics.median(inproc)

    fork_empty = empty_process_s(args.repeats, "forkserver")
    sub_empty = empty_process_s(args.repeats, "subprocess")
    fork_over, sub_over = [], []
    for r in runs[:4]:
        rec = run_in_forkserver(r, work, None, live)["run"]
        fork_over.append(rec["elapsed_s"] - rec["worker_time_s"])
        rec = run_in_subprocess(r, work, None, live)["run"]
        sub_over.append(rec["elapsed_s"] - rec["worker_time_s"])
    print(f"\nrun inside its process (median): {run_s:.3f} s  [baseline]")
    print("process isolation per run               seconds   / run time")
    for name, v in [
        ("empty run, forkserver", fork_empty),
        ("real run overhead, forkserver", statistics.median(fork_over)),
        ("empty run, fresh interpreter", sub_empty),
        ("real run overhead, fresh interpreter", statistics.median(sub_over)),
    ]:
        print(f"  {name:<37} {v:8.3f}   {v / run_s:8.3f}x")

    results = {1: [], 2: []}
    for _ in range(args.rounds):  # alternate, so a change in the machine's load hits both
        for w in (1, 2):
            results[w].append(sweep_rate(runs, w, work))
    print(
        f"\nlocal executor (forkserver), {args.rounds} alternating rounds"
        "   runs/min   failed   cores the runs got"
    )
    agg = {}
    for w in (1, 2):
        rate = statistics.median(r[0] for r in results[w])
        failed = sum(r[1] for r in results[w])
        cores = statistics.median(r[2] for r in results[w])
        agg[w] = (rate, cores)
        name = f"{w} worker" + ("s" if w > 1 else "")
        print(f"  {name:<48}{rate:8.1f}   {failed:6d}   {cores:6.2f}")
    speed, cores = agg[2][0] / agg[1][0], agg[2][1] / agg[1][1]
    print(
        f"  speed-up 2 vs 1 workers: {speed:.2f}x (target >= 1.7x); the runs got {cores:.2f}x "
        f"the CPU; speed-up per CPU obtained {speed / cores:.2f}"
    )
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
