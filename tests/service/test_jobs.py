"""Jobs over HTTP: a comparison that finishes (results, files, events), one cancelled, a race,
and one that survives a server restart with every run done exactly once."""

from __future__ import annotations

import importlib.util
import json
import os
import signal
import time
from pathlib import Path

import pytest

from tests.service.conftest import ROOT, Server

QUICK = """
[bench]
name = "quick"
tracks = ["aer1217", "mine.toml"]
seeds = 1
iterations = 200

[[planners]]
name = "biased-rrtstar"

[[planners]]
name = "ompl-rrtconnect"
"""


def slow(seeds: int, pause: float) -> str:
    return f"""
[bench]
name = "slow"
tracks = ["aer1217"]
seeds = {seeds}
iterations = 100

[[planners]]
name = "test-slow"
pause_s = {pause}
"""


def wait_for(client, job_id: str, until, timeout: float = 60) -> dict:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        job = client.get(f"/api/jobs/{job_id}").json()
        if until(job):
            return job
        time.sleep(0.2)
    raise AssertionError(f"job {job_id} never got there: {job}")


def events(client, job_id: str) -> list[tuple[str, dict]]:
    out, kind = [], None
    with client.stream("GET", f"/api/jobs/{job_id}/events") as r:
        assert r.headers["content-type"].startswith("text/event-stream")
        for line in r.iter_lines():
            if line.startswith("event: "):
                kind = line[7:]
            elif line.startswith("data: "):
                out.append((kind, json.loads(line[6:])))
    return out


FOREST = (Path(__file__).parents[2] / "experiments" / "tracks" / "forest.toml").read_text()


@pytest.fixture(scope="module")
def quick_job(client):
    r = client.post(
        "/api/jobs", json={"kind": "bench", "config": QUICK, "tracks": {"mine.toml": FOREST}}
    )
    assert r.status_code == 202, r.text
    return r.json()


def test_a_comparison_job_runs_to_the_end(client, quick_job):
    job_id = quick_job["id"]
    assert len(job_id) >= 20 and quick_job["url"] == f"/api/jobs/{job_id}"
    assert quick_job["total"] == 4 and quick_job["status"] in ("queued", "running")
    seen = events(client, job_id)
    assert seen[-1][0] == "end" and seen[-1][1]["status"] == "done"
    done = [d["done"] for _, d in seen]
    assert done == sorted(done) and done[-1] == 4
    assert job_id in [j["id"] for j in client.get("/api/jobs").json()["jobs"]]
    res = client.get(f"/api/jobs/{job_id}/results").json()
    assert len(res["runs"]) == 4 and all(r["status"] == "ok" for r in res["runs"])
    assert {r["track"] for r in res["runs"]} == {"aer1217", "mine"}  # shipped and uploaded
    # one summary row per track x planner, never pooled over tracks
    assert {(s["track"], s["label"]) for s in res["summary"]} == {
        (t, p) for t in ("aer1217", "mine") for p in ("biased-rrtstar", "ompl-rrtconnect")
    }
    assert all(s["runs"] == s["solved"] == 1 for s in res["summary"])
    assert client.get(f"/api/jobs/{job_id}").json()["summary"] == res["summary"]  # the index
    assert res["legs"] and "track_path" not in res["runs"][0]
    for name in ("report.html", "runs.parquet", "runs.csv", "legs.csv", "ompl.db"):
        assert name in res["files"]
    csv = client.get(f"/api/jobs/{job_id}/files/runs.csv")
    assert csv.status_code == 200 and csv.text.count("\n") >= 5
    plot = [f for f in res["files"] if f.startswith("plots/")][0]
    assert client.get(f"/api/jobs/{job_id}/files/{plot}").content[:4] == b"\x89PNG"
    assert client.get(f"/api/jobs/{job_id}/files/../job.json").status_code == 404
    assert client.get(f"/api/jobs/{job_id}/files/sweep.json").status_code == 404
    # the job's files name paths relative to the job, never the server's folders
    for name in [n for n in res["files"] if n.endswith((".csv", ".log", ".md", ".parquet"))]:
        data = client.get(f"/api/jobs/{job_id}/files/{name}").content
        assert b"/tmp/" not in data and str(ROOT).encode() not in data, name
    assert "input/mine.toml" in csv.text


def test_jobs_are_listed_a_page_at_a_time(client, quick_job):
    assert client.post("/api/jobs", json={"kind": "bench", "config": slow(1, 0.1)}).is_success
    first = client.get("/api/jobs", params={"limit": 1}).json()
    assert len(first["jobs"]) == 1 and first["next"] == first["jobs"][0]["id"]
    second = client.get("/api/jobs", params={"limit": 1, "before": first["next"]}).json()
    assert second["jobs"] and second["jobs"][0]["id"] != first["jobs"][0]["id"]
    assert second["jobs"][0]["created"] <= first["jobs"][0]["created"]  # newest first
    r = client.get("/api/jobs", params={"before": "nosuchjob"})
    assert r.status_code == 404 and r.json()["where"] == "before"
    assert client.get("/api/jobs", params={"limit": 0}).status_code == 422


def test_job_requests_name_no_server_file_and_load_no_code(client):
    for edit, where in (
        (lambda t: t.replace('"aer1217"', '"/etc/passwd"'), "config.bench.tracks[0]"),
        (lambda t: t.replace('"aer1217"', '"../tracks/forest.toml"'), "config.bench.tracks[0]"),
        (lambda t: t.replace('"aer1217"', '"*.toml"'), "config.bench.tracks[0]"),
        (lambda t: t.replace("seeds = 1", "seeds = 1\nplugins = ['os']"), "config.bench.plugins"),
        (
            lambda t: t.replace("iterations = 200", "iterations = 10000000"),
            "config.bench.iterations",
        ),
        (lambda t: t.replace("seeds = 1", "seeds = 40"), "config.bench"),
        (  # the cap counts every axis: 2 x 2 x 1 seed x 100000 trials
            lambda t: t.replace("seeds = 1", "seeds = 1\nfly = true\ntrials = 100000"),
            "config.bench",
        ),
        (lambda t: t.replace("seeds = 1", "seeds = 1\nwhen = 1979-05-27"), "config.bench.when"),
        (
            lambda t: t.replace(
                'name = "ompl-rrtconnect"', 'name = "ompl-rrtconnect"\nrange = 07:32:00'
            ),
            "config.planners[1].range",
        ),
        (
            lambda t: t.replace('name = "ompl-rrtconnect"', 'name = "nope"'),
            "config.planners[1].name",
        ),
        (lambda t: t + "\n[flight]\nvideo = '/tmp/x.gif'\n", "config"),
        (lambda t: "[bench\n", "config"),
    ):
        r = client.post(
            "/api/jobs",
            json={"kind": "bench", "config": edit(QUICK), "tracks": {"mine.toml": FOREST}},
        )
        assert r.status_code == 422, r.text
        assert r.json()["where"].startswith(where), r.json()
        assert "/work" not in r.text
    r = client.post(
        "/api/jobs",
        json={"kind": "race", "track_name": "aer1217", "flight": {"video": "/tmp/x.gif"}},
    )
    assert r.status_code == 422 and r.json()["where"].startswith("flight")
    for name in ("config.toml", "a\x00b.toml", "x" * 300 + ".toml", "../up.toml"):
        r = client.post(
            "/api/jobs",
            json={
                "kind": "bench",
                "config": QUICK.replace("mine.toml", name),
                "tracks": {name: FOREST},
            },
        )
        assert r.status_code == 422, (name, r.text)
        assert r.json()["where"].startswith(("tracks", "config.bench.tracks")), r.json()


def test_a_job_is_cancelled(client):
    r = client.post("/api/jobs", json={"kind": "bench", "config": slow(10, 2.0)})
    assert r.status_code == 202, r.text
    job_id = r.json()["id"]
    wait_for(client, job_id, lambda j: j["status"] == "running")
    assert client.delete(f"/api/jobs/{job_id}").status_code == 200
    job = wait_for(client, job_id, lambda j: j["status"] in ("cancelled", "done", "failed"))
    assert job["status"] == "cancelled" and job["done"] < 10
    assert client.delete("/api/jobs/nosuchjob").status_code == 404


def test_a_race_job_plans_and_flies(client):
    r = client.post(
        "/api/jobs",
        json={
            "kind": "race",
            "track_name": "aer1217",
            "planner": "ompl-rrtconnect",
            "iterations": 500,
            "flight": {"v_max": 2.0, "a_max": 4.0},
        },
    )
    assert r.status_code == 202, r.text
    job = wait_for(client, r.json()["id"], lambda j: j["status"] in ("done", "failed"), 120)
    assert job["status"] == "done", job
    run = client.get(f"/api/jobs/{job['id']}/results").json()["runs"][0]
    assert run["flown"] and run["flight_success"] and run["solved"]


@pytest.mark.skipif(
    importlib.util.find_spec("crazyflow") is None, reason="the crazyflow extra is not installed"
)
def test_a_race_job_flies_in_crazyflow(client):
    """A race job with `flight.sim = "crazyflow"` flies there (a child process of the job's
    runner, 15-30 s per flight on a loaded machine: JAX's import, build and compile)."""
    r = client.post(
        "/api/jobs",
        json={"kind": "race", "track_name": "aer1217", "flight": {"sim": "crazyflow"}},
    )
    assert r.status_code == 202, r.text
    job = wait_for(client, r.json()["id"], lambda j: j["status"] in ("done", "failed"), 240)
    assert job["status"] == "done", job.get("error")
    run = client.get(f"/api/jobs/{job['id']}/results").json()["runs"][0]
    assert run["flown"] and run["solved"]
    assert run["sim"] == "crazyflow"


def test_a_job_survives_a_restart_and_runs_each_run_once(tmp_path):
    jobs = tmp_path / "jobs"
    first = Server(jobs, token=None, workers=1).start()
    try:
        with first.client() as c:
            r = c.post("/api/jobs", json={"kind": "bench", "config": slow(4, 0.2)})
            assert r.status_code == 202, r.text
            job_id = r.json()["id"]
            wait_for(c, job_id, lambda j: j["done"] >= 2)
    finally:
        first.stop(signal.SIGKILL)  # no goodbye: the job's runner follows the server down
    runs_d = jobs / job_id / "out" / "runs.d"
    before = {p.name: p.read_bytes() for p in runs_d.glob("*.json")}
    assert 2 <= len(before) < 4
    second = Server(jobs, token=None, workers=1).start()
    try:
        with second.client() as c:
            listed = [j["id"] for j in c.get("/api/jobs").json()["jobs"]]
            assert job_id in listed  # listed again after the restart
            job = wait_for(c, job_id, lambda j: j["status"] in ("done", "failed"), 90)
            assert job["status"] == "done" and job["done"] == job["total"] == 4
            res = c.get(f"/api/jobs/{job_id}/results").json()
    finally:
        second.stop()
    after = {p.name: p.read_bytes() for p in runs_d.glob("*.json")}
    assert len(after) == 4 and len({r["run_id"] for r in res["runs"]}) == 4
    for name, content in before.items():  # saved before the restart: not run again
        assert after[name] == content


def _runner_pid(folder: Path) -> int:
    """The job runner's process (started by the server for this job's folder)."""
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            cmd = (proc / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if b"experiments.service.jobrun" in cmd and str(folder).encode() in cmd:
            return int(proc.name)
    raise AssertionError(f"no runner for {folder}")


def test_a_killed_runner_fails_naming_the_signal_and_resumes_without_repeats(server, client):
    r = client.post("/api/jobs", json={"kind": "bench", "config": slow(4, 0.3)})
    assert r.status_code == 202, r.text
    job_id = r.json()["id"]
    wait_for(client, job_id, lambda j: j["done"] >= 1)
    folder = server.jobs_dir / job_id
    os.kill(_runner_pid(folder), signal.SIGKILL)
    job = wait_for(client, job_id, lambda j: j["status"] == "failed")
    assert job["exit_code"] == -9 and "killed by SIGKILL" in job["error"], job
    assert f"/api/jobs/{job_id}/resume" in job["error"]
    before = {p.name: p.read_bytes() for p in (folder / "out" / "runs.d").glob("*.json")}
    assert 1 <= len(before) < 4
    assert client.post(f"/api/jobs/{job_id}/resume").status_code == 200
    job = wait_for(client, job_id, lambda j: j["status"] in ("done", "failed"), 90)
    assert job["status"] == "done" and job["done"] == 4, job
    after = {p.name: p.read_bytes() for p in (folder / "out" / "runs.d").glob("*.json")}
    assert all(after[n] == b for n, b in before.items())  # saved before: not run again
    r = client.post(f"/api/jobs/{job_id}/resume")
    assert r.status_code == 409 and "only a failed or cancelled job" in r.json()["error"]
