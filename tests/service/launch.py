"""Start the service for the tests: `python -m tests.service.launch --port P --jobs-dir D ...`.

The only way a planner plugin gets into the service: this launcher builds the app itself with
`ServiceOptions(plugins=...)` (the misbehaving planners of tests/experiments/plugin_planners.py).
`gateplan serve` has no such flag and a request cannot name a module.
"""

from __future__ import annotations

import argparse

import uvicorn

from experiments.service.app import ServiceOptions, create_app
from experiments.service.jobs import JobLimits

PLUGINS = ("tests.experiments.plugin_planners",)


def main() -> None:
    ap = argparse.ArgumentParser(allow_abbrev=False)
    ap.add_argument("--port", type=int, required=True)
    ap.add_argument("--jobs-dir", required=True)
    ap.add_argument("--token", default=None)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--line-workers", type=int, default=1)
    ap.add_argument("--queue", type=int, default=64)
    ap.add_argument("--plan-timeout", type=float, default=5.0)
    ap.add_argument("--max-iterations", type=int, default=100_000)
    ap.add_argument("--max-time-limit", type=float, default=10.0)
    ap.add_argument("--max-queued", type=int, default=4)
    args = ap.parse_args()
    app = create_app(
        ServiceOptions(
            token=args.token,
            workers=args.workers,
            line_workers=args.line_workers,
            jobs_dir=args.jobs_dir,
            max_queue=args.queue,
            plan_timeout=args.plan_timeout,
            max_iterations=args.max_iterations,
            max_time_limit=args.max_time_limit,
            job_limits=JobLimits(max_runs=50, max_queued=args.max_queued),
            plugins=PLUGINS,
        )
    )
    uvicorn.run(
        app,
        host="127.0.0.1",
        port=args.port,
        log_level="warning",
        access_log=False,
        timeout_graceful_shutdown=5,
    )


if __name__ == "__main__":
    main()
