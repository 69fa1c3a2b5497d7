"""The service under load and with many jobs: `python -m experiments.perf.service_load`.

Starts `gateplan serve` (2 plan workers, 1 racing-line worker) and prints:
- POST /api/plan (forest, the planner's defaults) with 1, 8, 32 and 50 clients: plans/s,
  p50 and p99 latency, errors; then 32 clients again while two time-optimal racing-line
  requests run in their own pool. The baseline is the same plan in this process: plans/s over
  1000 / its median is the share of one core's planning the service delivers.
- the jobs folder with 200 finished jobs of 100 runs each: the store's start-up and
  GET /api/jobs (one page of 200) against parsing every run record in this process (what
  listing did before the per-job index).
Targets (issue 16, printed beside the figures, not asserted): 1 client p50 <= 10 ms, p99 <=
25 ms; 32 clients >= 150 plans/s with p99 <= 1 s and 0 errors, also during the racing lines;
listing <= 50 ms; start-up <= 2 s. The machine may be shared: read the ratios.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import threading
import time
from pathlib import Path

import httpx

from experiments.perf.service import concurrent, in_process_ms, pct, sequential, start_server


def load_row(url: str, body: dict, clients: int, requests: int, base_ms: float) -> str:
    if clients == 1:
        times, errors = sequential(url, body, requests)
        rate = requests / sum(times)
        err = errors
    else:
        rate, times, kinds = concurrent(url, body, requests, clients)
        err = sum(kinds.values())
    p50, p99 = 1000 * statistics.median(times), 1000 * pct(times, 0.99)
    return (
        f"  {clients:>3} clients  {rate:7.1f} plans/s  p50 {p50:7.1f} ms  p99 {p99:7.1f} ms  "
        f"errors {err}  ({rate * base_ms / 1000:.2f}x one in-process planner)"
    )


def racing_lines(url: str, n: int) -> list[threading.Thread]:
    def one() -> None:
        with httpx.Client(base_url=url, timeout=600) as c:
            c.post(
                "/api/trajectory",
                json={"track_name": "forest", "method": "time-optimal", "rate": 10},
            )

    threads = [threading.Thread(target=one, daemon=True) for _ in range(n)]
    for t in threads:
        t.start()
    with httpx.Client(base_url=url, timeout=10) as c:  # until both are in the line pool
        for _ in range(200):
            if c.get("/api/health").json()["line_pending"] >= n:
                break
            time.sleep(0.05)
    return threads


def fake_jobs(root: Path, jobs: int, runs: int) -> None:
    """Finished comparison jobs as the runner leaves them: index files and run records."""
    from experiments.outputs import write_json

    record = {
        "run": {"run_id": "", "index": 0, "status": "ok", "track": "forest", "label": "x"},
        "legs": [{"leg": i, "waypoints": "[[0, 0, 1]]" * 40} for i in range(7)],
        "progress": [],
    }
    for j in range(jobs):
        folder = root / f"job{j:04d}"
        (folder / "out" / "runs.d").mkdir(parents=True)
        for r in range(runs):
            rec = {**record, "run": {**record["run"], "run_id": f"r{r}", "index": r}}
            write_json(folder / "out" / "runs.d" / f"r{r}.json", rec, indent=None)
        job = {
            "id": folder.name,
            "kind": "bench",
            "name": "fake",
            "lane": "plan",
            "status": "done",
            "created": round(time.time() - 3600 + j, 3),
            "started": None,
            "finished": None,
            "total": runs,
            "error": "",
            "exit_code": 0,
        }
        write_json(folder / "job.json", job, indent=None)
        progress = {"done": runs, "failed": 0, "summary": [], "bytes": 1000}
        write_json(folder / "progress.json", progress, indent=None)


def parse_every_run(root: Path) -> float:
    """The baseline: every run record parsed (what listing cost before the index), s."""
    t0 = time.perf_counter()
    for p in root.glob("*/out/runs.d/*.json"):
        json.loads(p.read_text())
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    ap.add_argument("--requests", type=int, default=2000, help="per row of the load table")
    ap.add_argument("--jobs", type=int, default=200)
    ap.add_argument("--runs", type=int, default=100)
    args = ap.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    body = {"track_name": "forest", "planner": "biased-rrtstar"}
    with tempfile.TemporaryDirectory(prefix="gateplan-load-") as tmp:
        root = Path(tmp) / "jobs"
        fake_jobs(root, args.jobs, args.runs)
        from experiments.service.jobs import JobStore

        t0 = time.perf_counter()
        store = JobStore(root)
        store.start()
        start_s = time.perf_counter() - t0
        store.close()
        parse_s = parse_every_run(root)
        proc, url, jobs = start_server(2, str(root), ("--line-workers", "1"))
        try:
            sequential(url, body, 20)  # warm
            base = in_process_ms(body, 20)
            print(f"POST /api/plan forest biased-rrtstar (defaults): in-process {base:.2f} ms")
            for clients in (1, 8, 32, 50):
                print(load_row(url, body, clients, args.requests, base))
            lines = racing_lines(url, 2)
            print("  during two time-optimal racing-line requests (their own pool):")
            print(load_row(url, body, 32, args.requests, base))
            still = httpx.get(url + "/api/health").json()["line_pending"]
            print(f"  (racing lines still running at the end: {still})")
            with httpx.Client(base_url=url, timeout=60) as c:
                c.get("/api/jobs", params={"limit": 200})
                times = []
                for _ in range(20):
                    t1 = time.perf_counter()
                    page = c.get("/api/jobs", params={"limit": 200}).json()
                    times.append(time.perf_counter() - t1)
            assert len(page["jobs"]) == min(200, args.jobs)
            med = 1000 * statistics.median(times)
            print(
                f"{args.jobs} jobs x {args.runs} runs: GET /api/jobs?limit=200 median {med:.1f} ms"
                f" (target <= 50), parsing every run record in-process {1000 * parse_s:.0f} ms "
                f"= {1000 * parse_s / med:.0f}x; store start-up {1000 * start_s:.0f} ms "
                "(target <= 2000)"
            )
            del lines
        finally:
            proc.terminate()
            proc.wait(60)
            jobs.cleanup()


if __name__ == "__main__":
    main()
