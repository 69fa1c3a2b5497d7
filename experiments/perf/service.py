"""The planning service under load: `python -m experiments.perf.service`.

Starts `gateplan serve` (2 plan workers) on a free loopback port, warms it, and prints:
- POST /api/plan latency one request at a time (median, p99), against the same plan computed
  in this process (the baseline: what the service adds is the ratio);
- throughput with 16 concurrent clients (plans/s) and the error count over all requests;
- each hostile track (the bad-input corpus, YAML alias bombs, deep nesting): its status code
  and time, and whether the next ordinary request is answered normally.
Targets (issue 11; printed beside the figures, not asserted): median <= 20 ms, p99 <= 100 ms,
>= 100 plans/s with 16 clients, 0 errors in 10,000 requests, hostile -> 4xx within 1 s.
"""

from __future__ import annotations

import argparse
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parents[2]  # the repository (experiments/perf/ is two down)
CORPUS = ROOT / "tests" / "experiments" / "bad_tracks"
HOSTILE = {
    "yaml alias bomb": "a: &a [x, x, x, x, x, x, x, x, x]\nb: &b [*a, *a, *a, *a, *a, *a, *a]\n"
    "c: &c [*b, *b, *b, *b, *b, *b, *b]\nd: &d [*c, *c, *c, *c, *c, *c]\n"
    "e: [*d, *d, *d, *d, *d, *d, *d, *d, *d]\n",
    "yaml nesting 50000": "a: " + "[" * 50000 + "]" * 50000 + "\n",
    "toml nesting 50000": "a = " + "[" * 50000 + "]" * 50000 + "\n",
    "toml inline tables 5000": "a = " + "{b = " * 5000 + "1" + "}" * 5000 + "\n",
    "60 kB of gates (parsed)": "name = 'x'\n" + "[[gates]]\nid = 1\ncenter = [0, 0, 1]\n" * 1800,
    "250 kB of gates": "name = 'x'\n" + "[[gates]]\nid = 1\ncenter = [0, 0, 1]\n" * 7000,
    "900 kB of gates": "name = 'x'\n" + "[[gates]]\nid = 1\ncenter = [0, 0, 1]\n" * 25000,
}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_server(
    workers: int, jobs_dir: str | None = None, extra: tuple[str, ...] = ()
) -> tuple[subprocess.Popen, str, tempfile.TemporaryDirectory]:
    """`gateplan serve` on a free port (jobs in `jobs_dir`, default a new temporary folder)."""
    port = free_port()
    jobs = tempfile.TemporaryDirectory(prefix="gateplan-bench-service-")
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "experiments.cli",
            "serve",
            "--port",
            str(port),
            "--workers",
            str(workers),
            "--jobs-dir",
            jobs_dir or jobs.name,
            "--queue",
            "64",
            *extra,
        ],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
    )
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        try:
            if httpx.get(url + "/api/health").status_code == 200:
                return proc, url, jobs
        except httpx.TransportError:
            time.sleep(0.2)
    proc.kill()
    raise SystemExit("the server did not start")


def pct(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(round(q * (len(ordered) - 1))))]


def in_process_ms(body: dict, n: int) -> float:
    """The baseline: the same plan in this process (track and world loaded once, warm)."""
    from experiments.service import ops

    ops.plan_op(body)
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        ops.plan_op(body)
        times.append(time.perf_counter() - t0)
    return 1000 * statistics.median(times)


def sequential(url: str, body: dict, n: int) -> tuple[list[float], int]:
    times, errors = [], 0
    with httpx.Client(base_url=url, timeout=60) as c:
        for _ in range(n):
            t0 = time.perf_counter()
            r = c.post("/api/plan", json=body)
            times.append(time.perf_counter() - t0)
            errors += r.status_code != 200
    return times, errors


def concurrent(
    url: str, body: dict, total: int, clients: int
) -> tuple[float, list[float], dict[str, int]]:
    """Plans/s, latencies and errors by kind (an HTTP status, or the client's own timeout)."""
    times: list[float] = []
    errors: dict[str, int] = {}
    lock = threading.Lock()
    left = [total]

    def client() -> None:
        with httpx.Client(base_url=url, timeout=120) as c:
            while True:
                with lock:
                    if left[0] == 0:
                        return
                    left[0] -= 1
                t0 = time.perf_counter()
                try:
                    code = c.post("/api/plan", json=body).status_code
                    kind = "" if code == 200 else f"HTTP {code}"
                except httpx.HTTPError as e:
                    kind = f"client {type(e).__name__} (120 s)"
                dt = time.perf_counter() - t0
                with lock:
                    times.append(dt)
                    if kind:
                        errors[kind] = errors.get(kind, 0) + 1

    threads = [threading.Thread(target=client) for _ in range(clients)]
    t0 = time.perf_counter()
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return total / (time.perf_counter() - t0), times, errors


def hostile(url: str, normal: dict) -> list[tuple[str, int, float, bool]]:
    texts = {p.name: p.read_text() for p in sorted(CORPUS.iterdir())}
    texts.update(HOSTILE)
    rows = []
    with httpx.Client(base_url=url, timeout=60) as c:
        for name, text in texts.items():
            fname = name if name.endswith((".toml", ".yaml")) else None
            t0 = time.perf_counter()
            r = c.post("/api/plan", json={"track": text, "filename": fname})
            dt = time.perf_counter() - t0
            nxt = c.post("/api/plan", json=normal).status_code == 200
            rows.append((name, r.status_code, dt, nxt))
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(allow_abbrev=False, description=__doc__.splitlines()[0])
    ap.add_argument("--track", default="forest")
    ap.add_argument("--planner", default="biased-rrtstar")
    ap.add_argument(
        "--iterations", type=int, default=None, help="per leg (default: the planner's defaults)"
    )
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--clients", type=int, default=16)
    ap.add_argument("--requests", type=int, default=10_000, help="for the throughput run")
    ap.add_argument("--sequential", type=int, default=200)
    args = ap.parse_args()
    body = {"track_name": args.track, "planner": args.planner}
    if args.iterations:
        body["iterations"] = args.iterations
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    proc, url, jobs = start_server(args.workers)
    try:
        sequential(url, body, 20)  # warm: every worker has the track and the planner loaded
        base = in_process_ms(body, max(5, args.sequential // 10))
        seq, seq_err = sequential(url, body, args.sequential)
        med, p99 = 1000 * statistics.median(seq), 1000 * pct(seq, 0.99)
        print(
            f"POST /api/plan {args.track} {args.planner} {body.get('iterations', 'defaults')}"
            f", {args.workers} workers"
        )
        print(f"  in-process plan (baseline)  median {base:8.2f} ms")
        print(
            f"  one client                  median {med:8.2f} ms  (target <= 20)  "
            f"p99 {p99:8.2f} ms (target <= 100)  = {med / base:.2f}x the baseline"
        )
        rate, times, err = concurrent(url, body, args.requests, args.clients)
        print(
            f"  {args.clients} clients                  {rate:8.1f} plans/s (target >= 100)  "
            f"median {1000 * statistics.median(times):.1f} ms  p99 "
            f"{1000 * pct(times, 0.99):.1f} ms  = {rate * base / 1000:.2f}x one in-process "
            "planner's rate"
        )
        kinds = ", ".join(f"{k}: {n}" for k, n in sorted(err.items()))
        print(
            f"  errors {seq_err + sum(err.values())} in {args.sequential + args.requests} "
            f"requests (target 0){' - ' + kinds if kinds else ''}"
        )
        rows = hostile(url, body)
        bad = [r for r in rows if not (400 <= r[1] < 500 and r[2] <= 1.0 and r[3])]
        worst = max(rows, key=lambda r: r[2])
        print(
            f"hostile tracks: {len(rows)} sent, {len(rows) - len(bad)} answered 4xx within 1 s "
            f"with the next request normal; slowest {worst[0]!r} {worst[2] * 1000:.0f} ms"
        )
        for name, code, dt, nxt in rows:
            if (name, code, dt, nxt) in bad or name in HOSTILE:
                print(
                    f"  {name:<28} {code}  {dt * 1000:7.1f} ms  next request "
                    f"{'ok' if nxt else 'FAILED'}"
                )
    finally:
        proc.terminate()
        proc.wait(30)
        jobs.cleanup()


if __name__ == "__main__":
    main()
