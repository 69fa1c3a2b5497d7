"""`gateplan serve` as the README starts it: from a fresh empty folder, no options but a free
port. A comparison and a race run through the API to `done`, their report.html downloads, the
race answers what `gateplan race` answers, and a busy port is one line and exit 2."""

from __future__ import annotations

import json
import subprocess
import sys
import time

import httpx

from tests.service.conftest import env, without_timing

COMPARISON = """
[bench]
name = "readme"
tracks = ["aer1217"]
seeds = 1
iterations = 200

[[planners]]
name = "biased-rrtstar"

[[planners]]
name = "ompl-rrtconnect"
"""


def wait_done(c: httpx.Client, job_id: str, timeout: float = 240) -> dict:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        job = c.get(f"/api/jobs/{job_id}").json()
        if job["status"] in ("done", "failed", "cancelled"):
            return job
        time.sleep(0.5)
    raise AssertionError(f"job {job_id} never finished: {job}")


def test_jobs_work_as_the_readme_starts_the_server(readme_server, tmp_path):
    folder, _, url, log = readme_server
    with httpx.Client(base_url=url, timeout=60) as c:
        bench = c.post("/api/jobs", json={"kind": "bench", "config": COMPARISON})
        race = c.post("/api/jobs", json={"kind": "race", "track_name": "aer1217"})
        assert bench.status_code == 202 and race.status_code == 202, (bench.text, race.text)
        assert c.post("/api/validate", json={"track_name": "forest"}).status_code == 200
        for r in (bench, race):
            job = wait_done(c, r.json()["id"])
            assert job["status"] == "done", job
            assert job["done"] == job["total"] and job["failed"] == 0, job
            report = c.get(f"/api/jobs/{job['id']}/files/report.html")
            assert report.status_code == 200 and report.headers["content-type"].startswith(
                "text/html"
            )
            assert "<html" in report.text and str(folder) not in report.text
        res = c.get(f"/api/jobs/{race.json()['id']}/results").json()
    assert (folder / "gateplan-jobs" / bench.json()["id"] / "out" / "runs.parquet").is_file()
    run = res["runs"][0]
    assert run["solved"] and run["flown"] and run["flight_success"], run
    assert len(res["race"]["flown_path"]) > 10

    # the same race from the command line: the same plan, leg by leg
    out = subprocess.run(
        [sys.executable, "-m", "experiments.cli", "race", "aer1217", "--out", "r", "--no-plots"],
        cwd=tmp_path,
        env=env(),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    cli_plan = json.loads((tmp_path / "r" / "plan.json").read_text())
    assert without_timing(res["race"]["plan"]) == without_timing(cli_plan)
    cli_flight = json.loads((tmp_path / "r" / "flight.json").read_text())
    assert res["race"]["flight"]["gates_passed"] == cli_flight["gates_passed"]
    # what the operator reads: the start line, no library's warnings (the bodies were validated)
    assert "Warning" not in log.read_text(), log.read_text()


def test_a_busy_port_is_one_line_and_exit_2(readme_server, tmp_path):
    _, port, _, _ = readme_server
    r = subprocess.run(
        [sys.executable, "-m", "experiments.cli", "serve", "--port", str(port)],
        cwd=tmp_path,
        env=env(),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert r.stdout == ""  # nothing claims to be serving
    assert r.stderr.strip().splitlines() == [
        f"gateplan serve: --port {port}: cannot listen on 127.0.0.1:{port} (in use)"
    ]
