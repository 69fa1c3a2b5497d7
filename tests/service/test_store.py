"""The service's parts without a server: the job store's index and queue, the runner's output
cap, the runs counted over every axis, the race settings, the token rules, the worker pool's
liveness check."""

from __future__ import annotations

import argparse
import asyncio
import io
import json
import threading

import pytest

from experiments.service.auth import resolve_token
from experiments.service.jobs import JobBusy, JobLimits, JobStore, _drain
from experiments.service.submit import race_settings, sweep_settings, total_runs
from planners.errors import InputError


def test_the_queue_cap_is_atomic(tmp_path):
    store = JobStore(tmp_path, limits=JobLimits(max_queued=8))
    got, busy = [], []
    barrier = threading.Barrier(20)

    def submit():
        barrier.wait()
        try:
            got.append(store.reserve())
        except JobBusy:
            busy.append(1)

    threads = [threading.Thread(target=submit) for _ in range(20)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(got) == 8 and len(busy) == 12
    store.discard(got[0])
    assert store.reserve()  # a discarded reservation frees its place


def test_listing_reads_the_index_not_the_runs(tmp_path):
    """Each job's counts and summary come from its index files: run records that do not even
    parse change nothing, and the listing pages newest first."""
    store = JobStore(tmp_path, limits=JobLimits(max_queued=100))  # no runner: all wait
    ids = []
    for i in range(30):
        job_id = store.reserve()
        store.enqueue(job_id, "bench", f"job{i}", "plan", 100)
        folder = store.folder(job_id)
        runs_d = folder / "out" / "runs.d"
        runs_d.mkdir(parents=True)
        for k in range(100):
            (runs_d / f"run{k}.json").write_text("not json")
        summary = [{"track": "forest", "label": "ompl-rrt", "runs": 100}]
        (folder / "progress.json").write_text(
            json.dumps({"done": 100, "failed": 3, "summary": summary})
        )
        ids.append(job_id)
    page = store.page(10, None)
    assert len(page["jobs"]) == 10 and page["next"] == page["jobs"][-1]["id"]
    assert all(j["done"] == 100 and j["failed"] == 3 for j in page["jobs"])
    assert page["jobs"][0]["summary"][0]["track"] == "forest"
    seen = [j["id"] for j in page["jobs"]]
    while page["next"]:
        page = store.page(10, page["next"])
        seen += [j["id"] for j in page["jobs"]]
    assert sorted(seen) == sorted(ids) and len(seen) == 30


def test_a_runners_output_is_capped(tmp_path):
    log = tmp_path / "job.log"
    _drain(io.BufferedReader(io.BytesIO(b"x" * 5000)), log, 1000)
    text = log.read_bytes()
    assert text.startswith(b"x" * 1000) and b"[4000 more bytes of output not kept]" in text
    assert len(text) < 1100


def test_runs_are_counted_over_every_axis():
    config = sweep_settings(
        {
            "bench": {
                "tracks": ["a.toml", "b.toml"],
                "seeds": 3,
                "iterations": 10,
                "fly": True,
                "trials": 5,
                "uncertainty": ["inflate", "nominal"],
                "trajectory": ["spline", "time-optimal"],
            },
            "planners": [{"name": "ompl-rrt"}, {"name": "ompl-rrtconnect"}],
        }
    )
    assert total_runs(config) == 2 * 2 * 3 * 5 * 2 * 2


def test_a_service_race_has_the_settings_of_gateplan_race():
    """The same values as a race request and as `gateplan race` flags: one RaceSettings."""
    from experiments.cli import build_parser
    from experiments.cli.options import settings_from
    from experiments.service.models import RaceJob

    argv = ["race", "forest", "--planner", "ompl-rrtconnect", "--seed", "3", "--v-max", "2.5"]
    parser, _ = build_parser("race")
    cli = settings_from(parser.parse_args(argv))
    job = RaceJob(
        kind="race", track_name="forest", planner="ompl-rrtconnect", seed=3, flight={"v_max": 2.5}
    )
    assert race_settings(job) == cli
    assert cli.plan.iterations is None  # the planner's own stopping rule, in both
    default = race_settings(RaceJob(kind="race", track_name="forest"))
    assert default == settings_from(parser.parse_args(["race"]))


@pytest.mark.parametrize(
    "flag, file_text, env, message",
    [
        ("short", None, None, "--token: the token is 5 characters, at least 16"),
        ("has a space in it ok", None, None, "--token: the token holds whitespace"),
        (None, "  padded-token-0123456789\n", None, "the token holds whitespace"),
        (None, None, "tiny", "$GATEPLAN_TOKEN: the token is 4 characters"),
        ("0123456789abcdef", None, "0123456789abcdef", "--token and $GATEPLAN_TOKEN"),
    ],
)
def test_bad_tokens_are_refused_in_one_line(tmp_path, monkeypatch, flag, file_text, env, message):
    monkeypatch.delenv("GATEPLAN_TOKEN", raising=False)
    if env is not None:
        monkeypatch.setenv("GATEPLAN_TOKEN", env)
    path = None
    if file_text is not None:
        path = tmp_path / "token"
        path.write_text(file_text)
    with pytest.raises(InputError) as e:
        resolve_token(flag, str(path) if path else None)
    assert len(e.value.lines) == 1 and message in e.value.lines[0]


def test_good_tokens_from_each_source(tmp_path, monkeypatch):
    monkeypatch.delenv("GATEPLAN_TOKEN", raising=False)
    path = tmp_path / "token"
    path.write_text("file-token-0123456789\n")
    assert resolve_token(None, str(path)) == "file-token-0123456789"
    monkeypatch.setenv("GATEPLAN_TOKEN", "env-token-0123456789")
    assert resolve_token(None, None) == "env-token-0123456789"
    monkeypatch.delenv("GATEPLAN_TOKEN")
    assert resolve_token("flag-token-0123456789", None) == "flag-token-0123456789"
    assert resolve_token(None, None) is None
    with pytest.raises(InputError, match="cannot read it"):
        resolve_token(None, str(tmp_path / "missing"))


def test_a_worker_killed_while_idle_is_replaced_and_the_request_served():
    from experiments.service.pool import WorkerPool

    pool = WorkerPool(1, max_queue=4)
    pool.start()
    try:
        (worker,) = pool._all
        worker.proc.kill()
        worker.proc.join(10)
        answer = asyncio.run(pool.run("plan", {"track_name": "aer1217", "iterations": 100}, 60))
        assert json.loads(answer)["solved"]
        assert pool.deaths == 1 and pool.crashes == 0
    finally:
        pool.close()


def test_serve_flags_parse():
    from experiments.cli import build_parser

    parser, _ = build_parser("serve")
    args = parser.parse_args(["serve", "--token-file", "t", "--line-workers", "2"])
    assert isinstance(args, argparse.Namespace)
    assert args.token_file == "t" and args.line_workers == 2


@pytest.mark.parametrize(
    "model, key, low, high",
    [
        ("TrajectorySettings", "v_max", 0.05, 50.0),
        ("TrajectorySettings", "a_max", 0.01, 500.0),
        ("TrajectorySettings", "gain", 0.05, 50.0),
        ("TrajectorySettings", "max_spacing", 0.001, 10.0),
        ("PlanOptions", "approach", 0.01, 10.0),
        ("FlightSettings", "takeoff_duration", 0.1, 60.0),
        ("FlightSettings", "land_duration", 0.1, 60.0),
    ],
)
def test_every_number_is_bounded_where_it_is_defined(model, key, low, high):
    """One physical range per setting, in the settings layer: the library refuses what is
    outside it, and the service's request schema carries the same range."""
    import experiments.settings as es
    from experiments.service import models

    cls = getattr(es, model)
    for bad in (5e-324, 1e-300, low * 0.99, high * 1.01):
        with pytest.raises(InputError, match=key):
            cls(**{key: bad})
    assert getattr(cls(**{key: low}), key) == low
    schema = models.RaceJob.model_json_schema()
    props = (
        schema["$defs"]["RemoteFlight"]["properties"]
        if model != "PlanOptions"
        else schema["properties"]
    )
    if key in props:
        assert props[key]["minimum"] == low and props[key]["maximum"] == high
    rate = models.TrajectoryRequest.model_json_schema()["properties"]["rate"]
    assert (rate["minimum"], rate["maximum"]) == (1.0, 1000.0)


def _bench_job(folder, config: str):
    """A comparison job's folder as the service prepares it (`prepare_bench`)."""
    from experiments.service.submit import prepare_bench

    (folder / "input").mkdir(parents=True)
    prepare_bench(folder / "input", config, {}, JobLimits())
    return folder


def _runner(folder, *flags: str):
    """The job's runner, started as the service starts it; its finished process."""
    import subprocess
    import sys

    from tests.service.conftest import ROOT, env

    argv = [sys.executable, "-m", "experiments.service.jobrun", str(folder), *flags]
    return subprocess.run(argv, cwd=ROOT, env=env(), capture_output=True, text=True, timeout=300)


def _one_planner(name: str, seeds: int, iterations: int) -> str:
    return (
        f'[bench]\nname = "{name}"\ntracks = ["aer1217"]\nseeds = {seeds}\n'
        f'iterations = {iterations}\n\n[[planners]]\nname = "ompl-rrtconnect"\n'
    )


def test_a_job_past_its_output_cap_is_stopped(tmp_path):
    """The runner watches its out/ folder: past --max-bytes the sweep stops the clean way
    (saved runs kept, resumable) and the runner exits 3 saying why."""
    folder = _bench_job(tmp_path / "job", _one_planner("big", 40, 100))
    r = _runner(folder, "--max-bytes", "1000")
    assert r.returncode == 3, (r.stdout, r.stderr)
    assert "passed 1000 bytes" in r.stdout
    progress = json.loads((folder / "progress.json").read_text())
    assert progress["done"] < 40  # stopped early; what was saved is kept


def test_a_comparison_runs_the_checked_settings_not_its_file_read_back(tmp_path):
    """The runner takes the SweepConfig the service validated (kept in request.json), not
    input/sweep.toml read back: that file stays as the user wrote it (`gateplan bench` can run
    it again), and editing it after submission changes nothing the job runs."""
    config = _one_planner("tiny", 2, 50)
    folder = _bench_job(tmp_path / "job", config)
    sweep = folder / "input" / "sweep.toml"
    assert sweep.read_text() == config
    sweep.write_text(config.replace("seeds = 2", "seeds = 5"))
    r = _runner(folder)
    assert r.returncode == 0, (r.stdout, r.stderr)
    assert "2 of 2 runs, 0 failed" in r.stdout


@pytest.mark.parametrize(
    "text, why",
    [
        ('[bench]\nname = "\ud800"\n', "lone surrogate"),
        ("[bench]\x00\n", "NUL"),
        ("[bench]\nwhen = 1979-05-27T07:32:00Z\n", "bench.tracks: missing required key"),
    ],
)
def test_a_config_text_is_refused_in_one_line_before_anything_is_written(tmp_path, text, why):
    from experiments.service.ops import RequestError
    from experiments.service.submit import prepare_bench

    with pytest.raises(RequestError) as e:
        prepare_bench(tmp_path, text, {}, JobLimits())
    assert why in e.value.lines[0] and e.value.where.startswith("config")
    assert not (tmp_path / "sweep.toml").exists()


def test_crazyflow_without_the_extra_is_refused_when_submitted(tmp_path, monkeypatch):
    """A race or a comparison flying in crazyflow on a server without the extra: one line
    naming the key when the job is submitted (a 422), not a job that fails later."""
    import importlib.util

    from experiments.service.models import RaceJob
    from experiments.service.ops import RequestError
    from experiments.service.submit import prepare_bench, prepare_race

    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util,
        "find_spec",
        lambda name, *a: None if name == "crazyflow" else real(name, *a),
    )
    race = RaceJob(kind="race", track_name="forest", flight={"sim": "crazyflow"})
    with pytest.raises(RequestError) as e:
        prepare_race(tmp_path, race)
    assert e.value.where == "flight.sim" and len(e.value.lines) == 1
    assert "crazyflow is not installed" in e.value.lines[0]
    config = (
        '[bench]\ntracks = ["forest"]\nseeds = 1\niterations = 100\n'
        'fly = true\nsim = ["pybullet", "crazyflow"]\n[[planners]]\nname = "biased-rrtstar"\n'
    )
    with pytest.raises(RequestError) as e:
        prepare_bench(tmp_path, config, {}, JobLimits())
    assert e.value.where == "config.bench.sim" and len(e.value.lines) == 1
    assert not list(tmp_path.iterdir())  # refused before anything was written
