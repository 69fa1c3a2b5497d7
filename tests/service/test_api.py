"""The service's endpoints and error codes, over real HTTP against a real server process."""

from __future__ import annotations

import concurrent.futures
import json
import subprocess
import sys

import httpx
import pytest

from tests.service.conftest import ROOT, Server, without_timing

CORPUS = ROOT / "tests" / "experiments" / "bad_tracks"
TRACKS = ROOT / "experiments" / "tracks"
# wall-clock figures: the only keys that may differ (warmup_s: 0 once the process is warm)


def test_health_planners_tracks(client):
    h = client.get("/api/health").json()
    assert h["status"] == "ok" and h["version"]
    planners = {p["name"]: p for p in client.get("/api/planners").json()}
    ours = planners["biased-rrtstar"]
    assert ours["available"] and ours["description"]
    assert {p["name"] for p in ours["parameters"]} >= {"goal_bias"}
    assert all({"type", "default"} <= set(p) for p in ours["parameters"])
    # every registered planner, available or not, each with its own colour from the palette
    from experiments.palette import planner_colors
    from planners.registry import all_planners

    assert set(planners) >= {s.name for s in all_planners()}
    # told apart among the server's registered planners (its plugins may differ from ours)
    expected = planner_colors(list(planners))
    assert all(p["color"] == expected[name] for name, p in planners.items())
    shipped = [p["color"] for n, p in planners.items() if not n.startswith("test-")]
    assert len(set(shipped)) == len(shipped)
    assert not planners["ompl-aorrtc"]["available"] if "ompl-aorrtc" in planners else True
    tracks = {t["name"]: t for t in client.get("/api/tracks").json()}
    assert {"aer1217", "forest", "low-loop"} <= set(tracks)
    assert tracks["aer1217"]["default"] and tracks["forest"]["gates"] == 6


def test_validate_by_name_and_text(client):
    by_name = client.post("/api/validate", json={"track_name": "forest"}).json()
    text = (TRACKS / "forest.toml").read_text()
    by_text = client.post("/api/validate", json={"track": text}).json()
    assert by_name["valid"] and by_name["summary"][0].startswith("track ")
    assert by_text["geometry"] == by_name["geometry"]
    assert len(by_name["geometry"]["parts"]) == len(by_name["geometry"]["inflated"])
    yaml = client.post(
        "/api/validate",
        json={"track": (TRACKS / "aer1217.yaml").read_text(), "filename": "aer1217.yaml"},
    )
    assert yaml.status_code == 200, yaml.text
    wrong = client.post("/api/validate", json={"track": text, "format": "lsy"})
    assert wrong.status_code == 422 and wrong.json()["where"] == "format"


@pytest.mark.parametrize("path", sorted(CORPUS.iterdir()), ids=lambda p: p.name)
def test_bad_track_corpus_is_422_naming_the_key(client, path):
    r = client.post("/api/validate", json={"track": path.read_text(), "filename": path.name})
    assert r.status_code == 422, r.text
    body = r.json()
    expect = path.read_text().splitlines()[0].removeprefix("# expect: ")
    assert any(expect in p["error"] for p in body["problems"]), body
    assert "/tmp" not in r.text and str(ROOT) not in r.text  # no server path in a message


HOSTILE = {
    "yaml-aliases": "a: &a [x, x, x, x, x, x, x, x]\nb: &b [*a, *a, *a, *a, *a, *a, *a]\n"
    "c: &c [*b, *b, *b, *b, *b, *b, *b]\nd: [*c, *c, *c, *c, *c, *c, *c]\n",
    "yaml-deep": "a: " + "[" * 5000 + "]" * 5000 + "\n",
    "toml-deep": "a = " + "[" * 5000 + "]" * 5000 + "\n",
    "toml-inline-deep": "a = " + "{b = " * 2000 + "1" + "}" * 2000 + "\n",
    "nul": 'name = "x\x00"\n',
    "binary": "\udcff\udcfe".encode("utf-8", "surrogateescape").decode("latin-1"),
}


@pytest.mark.parametrize("name", sorted(HOSTILE))
def test_hostile_tracks_are_refused_and_the_server_answers_next(client, name):
    r = client.post("/api/validate", json={"track": HOSTILE[name]})
    assert 400 <= r.status_code < 500, r.text
    assert client.post("/api/validate", json={"track_name": "forest"}).status_code == 200


def test_error_codes(server, client):
    # 401: no token, a wrong one, and a non-bearer scheme
    assert httpx.get(server.url + "/api/health").status_code == 401
    bad = httpx.get(server.url + "/api/health", headers={"Authorization": "Bearer nope"})
    assert bad.status_code == 401 and bad.json()["error"]
    assert (
        httpx.get(
            server.url + "/api/health", headers={"Authorization": f"Basic {server.token}"}
        ).status_code
        == 401
    )
    # 413: a body over 1 MB
    big = client.post(
        "/api/plan",
        content=b"{" + b" " * (1024 * 1024 + 10) + b"}",
        headers={"Content-Type": "application/json"},
    )
    assert big.status_code == 413 and big.json()["error"]

    def chunks():  # no Content-Length: a chunked body, counted as it streams
        for _ in range(1100):
            yield b" " * 1024

    chunked = client.post(
        "/api/plan", content=chunks(), headers={"Content-Type": "application/json"}
    )
    assert chunked.status_code == 413 and "over 1048576 bytes" in chunked.json()["error"]
    # 422: a budget over the server's cap, an unknown key, an unknown planner or parameter
    r = client.post("/api/plan", json={"track_name": "forest", "iterations": 10**7})
    assert r.status_code == 422 and r.json()["where"] == "iterations"
    r = client.post("/api/plan", json={"track_name": "forest", "time_limit": 60})
    assert r.status_code == 422 and r.json()["where"] == "time_limit"
    r = client.post("/api/plan", json={"track_name": "forest", "path": "/etc/passwd"})
    assert r.status_code == 422 and r.json()["where"] == "path"
    r = client.post("/api/plan", json={"track_name": "forest", "planner": "nope"})
    assert r.status_code == 422 and r.json()["where"] == "planner"
    r = client.post("/api/plan", json={"track_name": "forest", "params": {"bogus": 1}})
    assert r.status_code == 422 and r.json()["where"].startswith("params")
    r = client.post("/api/plan", json={"track_name": "../../etc/passwd"})
    assert r.status_code == 422 and r.json()["where"] == "track_name"
    r = client.post("/api/plan", content=b"not json", headers={"Content-Type": "application/json"})
    assert r.status_code == 422
    # 404: unknown routes, jobs and files
    assert client.get("/api/nothing").status_code == 404
    assert client.get("/api/jobs/doesnotexist").status_code == 404
    assert client.get("/api/jobs/doesnotexist/files/report.html").status_code == 404


def test_a_crashing_planner_costs_one_request(client):
    for planner in ("test-abort", "test-raise"):
        r = client.post(
            "/api/plan", json={"track_name": "aer1217", "planner": planner, "iterations": 100}
        )
        assert r.status_code == 500, r.text
        assert (
            ("SIGABRT" in r.json()["error"])
            if planner == "test-abort"
            else "blew up on purpose" in r.json()["error"]
        )
    for _ in range(3):  # the other worker answers while the crashed one is replaced
        ok = client.post("/api/plan", json={"track_name": "aer1217", "iterations": 100})
        assert ok.status_code == 200 and ok.json()["solved"]
    assert client.get("/api/health").json()["crashes"] >= 1


def cli_plan(seed: int, iterations: int) -> dict:
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "experiments.cli",
            "plan",
            "--seed",
            str(seed),
            "--iterations",
            str(iterations),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
        env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin"},
    )
    return json.loads(out.stdout[: out.stdout.rindex("}") + 1])


def test_50_concurrent_plans_equal_the_command_line(client):
    seeds, iterations = (0, 1, 2), 300
    with concurrent.futures.ThreadPoolExecutor(4) as ex:
        cli = {s: ex.submit(cli_plan, s, iterations) for s in seeds}
        with (
            httpx.Client(base_url=str(client.base_url), headers=client.headers, timeout=120) as c,
            concurrent.futures.ThreadPoolExecutor(50) as many,
        ):
            answers = list(
                many.map(
                    lambda i: (
                        i % 3,
                        c.post(
                            "/api/plan",
                            json={"track_name": "aer1217", "seed": i % 3, "iterations": iterations},
                        ),
                    ),
                    range(50),
                )
            )
        expected = {s: without_timing(f.result()) for s, f in cli.items()}
    for seed, r in answers:
        assert r.status_code == 200, r.text
        assert without_timing(r.json()) == expected[seed]
    assert all(expected[s]["solved"] for s in seeds)


def test_trajectory(client):
    r = client.post(
        "/api/trajectory",
        json={"track_name": "aer1217", "iterations": 300, "v_max": 2.0, "a_max": 4.0, "rate": 20},
    )
    assert r.status_code == 200, r.text
    body = r.json()
    traj = body["trajectory"]
    assert body["solved"] and body["plan"]["solved"]
    assert traj["v_max"] == 2.0 and traj["a_max"] == 4.0
    assert len(traj["t"]) == len(traj["pos"]) == len(traj["vel"])
    assert traj["t"][1] - traj["t"][0] == pytest.approx(0.05)
    assert traj["t"][-1] == pytest.approx(traj["duration_s"])
    assert traj["speed_max"] <= 2.0 * (1 + 1e-5)  # the time-scaling tolerance
    assert traj["pos"][0] == pytest.approx(body["plan"]["waypoints"][0], abs=1e-6)
    # what ran, honestly: the spline was asked for and made; no optimiser, no bound
    assert traj["requested"] == traj["method"] == "spline" and traj["fallback"] is False
    assert traj["fallback_reason"] is None and traj["optimiser_status"] is None
    assert traj["bound_lap_s"] is None and traj["ratio"] is None
    r = client.post("/api/trajectory", json={"track_name": "aer1217", "v_max": 0})
    assert r.status_code == 422 and r.json()["where"] == "v_max"


@pytest.mark.parametrize("key", ["v_max", "a_max", "gain", "max_spacing", "approach", "rate"])
@pytest.mark.parametrize("tiny", [5e-324, 1e-300])
def test_tiny_numbers_are_422_at_their_bound(client, key, tiny):
    r = client.post("/api/trajectory", json={"track_name": "forest", "scaling": "gain", key: tiny})
    assert r.status_code == 422, r.text
    assert r.json()["where"] == key and "greater than or equal" in r.json()["error"]


def test_answers_are_bounded(client):
    """A trajectory answer of more than 100000 samples is refused, saying which rate fits; so
    is, before any work, a spline of more waypoints than the cap."""
    slow = {"track_name": "forest", "iterations": 300, "v_max": 0.05}
    r = client.post("/api/trajectory", json={**slow, "rate": 1000})
    assert r.status_code == 422 and r.json()["where"] == "rate", r.text
    assert "at most 100000" in r.json()["error"] and "ask for rate <=" in r.json()["error"]
    fits = float(r.json()["error"].split("rate <= ")[1].split(" Hz")[0])
    ok = client.post("/api/trajectory", json={**slow, "rate": fits})
    assert ok.status_code == 200, ok.text
    assert 99_000 < len(ok.json()["trajectory"]["t"]) <= 100_000
    r = client.post(
        "/api/trajectory",
        json={"track_name": "forest", "iterations": 300, "max_spacing": 0.001, "rate": 1},
    )
    assert r.status_code in (200, 422), r.text  # 36-45 m of path: near the waypoint cap
    if r.status_code == 422:
        assert r.json()["where"] == "max_spacing" and "ask for max_spacing >=" in r.text


def test_a_track_is_given_one_way(client):
    text = (TRACKS / "forest.toml").read_text()
    for body in ({"track": text, "track_name": "forest"}, {}):
        for route in ("/api/validate", "/api/plan"):
            r = client.post(route, json=body)
            assert r.status_code == 422 and r.json()["where"] == "track", r.text
    r = client.post("/api/jobs", json={"kind": "race", "track": text, "track_name": "forest"})
    assert r.status_code == 422 and r.json()["where"] == "track", r.text


def test_time_optimal_trajectory(client):
    """The racing line (seconds on aer1217) through the service: no faster spline fallback,
    and a lap no slower than the spline's on the same plan."""
    ask = {"track_name": "aer1217", "iterations": 300, "rate": 20}
    spline = client.post("/api/trajectory", json=ask)
    r = client.post("/api/trajectory", json={**ask, "method": "time-optimal"}, timeout=330)
    assert spline.status_code == 200 and r.status_code == 200, r.text
    traj = r.json()["trajectory"]
    assert traj["scaling"] == "time-optimal" and traj["fallback"] is False, traj
    assert traj["requested"] == traj["method"] == "time-optimal" and traj["optimiser_status"]
    assert traj["fallback_reason"] is None
    assert traj["bound_kind"] == "reference"  # the compiled line's own point mass, no bound
    if traj["bound_lap_s"] is not None:  # the point-mass bound, when it was solved
        assert traj["ratio"] == pytest.approx(traj["lap_duration_s"] / traj["bound_lap_s"])
    assert traj["lap_duration_s"] <= spline.json()["trajectory"]["lap_duration_s"]
    assert without_timing(r.json()["plan"]) == without_timing(spline.json()["plan"])


def test_pages_work_offline(server, client):
    page = httpx.get(server.url + "/")
    docs = httpx.get(server.url + "/docs")
    assert page.status_code == 200 and docs.status_code == 200
    for html in (page.text, docs.text):
        assert "http://" not in html and "https://" not in html  # nothing from a CDN
    js = httpx.get(server.url + "/static/app.js")
    assert js.status_code == 200 and "https://" not in js.text
    spec = httpx.get(server.url + "/openapi.json").json()
    assert "/api/plan" in spec["paths"] and "/api/jobs/{job_id}/events" in spec["paths"]
    assert spec["paths"]["/api/plan"]["post"]["security"] == [{"bearer": []}]


@pytest.fixture(scope="module")
def small_server(tmp_path_factory):
    s = Server(
        tmp_path_factory.mktemp("small"), token=None, workers=1, queue=1, plan_timeout=2
    ).start()
    yield s
    s.stop()


def test_hang_is_504_and_a_full_queue_429(small_server):
    with small_server.client() as c, concurrent.futures.ThreadPoolExecutor(3) as ex:
        hang = ex.submit(
            c.post, "/api/plan", json={"track_name": "aer1217", "planner": "test-hang"}
        )
        for _ in range(100):  # until the hanging request holds the only worker
            if c.get("/api/health").json()["pending"] == 1:
                break
        queued = ex.submit(c.post, "/api/plan", json={"track_name": "aer1217", "iterations": 100})
        for _ in range(100):
            if c.get("/api/health").json()["pending"] == 2:
                break
        full = c.post("/api/plan", json={"track_name": "aer1217", "iterations": 100})
        assert full.status_code == 429, full.text
        assert hang.result().status_code == 504
        assert "2 s" in hang.result().json()["error"]
        assert queued.result().status_code == 200  # served by the worker that replaced it


def test_a_racing_line_past_the_timeout_is_504_and_plans_go_on_meanwhile(small_server):
    """Minutes of IPOPT on forest, in the racing-line pool: plans (one plan worker, a queue of
    one) are answered while it runs; the line's worker is stopped at --plan-timeout, the reason
    says why, and the next racing line is answered by its replacement."""
    with small_server.client() as c, concurrent.futures.ThreadPoolExecutor(1) as ex:
        line = ex.submit(
            c.post,
            "/api/trajectory",
            json={"track_name": "forest", "method": "time-optimal", "refine": True},
        )
        for _ in range(100):
            if c.get("/api/health").json()["line_pending"] == 1:
                break
        for _ in range(3):
            plan = c.post("/api/plan", json={"track_name": "aer1217", "iterations": 100})
            assert plan.status_code == 200, plan.text
        assert c.get("/api/health").json()["line_pending"] == 1  # still going meanwhile
        r = line.result()
        assert r.status_code == 504, r.text
        assert "2 s" in r.json()["error"] and "racing line" in r.json()["error"]


def test_serve_refuses_a_public_address_without_a_token():
    r = subprocess.run(
        [sys.executable, "-m", "experiments.cli", "serve", "--host", "0.0.0.0"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
        env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin"},
    )
    assert r.returncode == 2
    assert r.stderr.strip() == (
        "gateplan serve: --host 0.0.0.0: binding beyond this machine needs a token "
        "(--token-file FILE, $GATEPLAN_TOKEN or --token; clients send Authorization: "
        "Bearer TOKEN)"
    )
