"""Outputs never lose data: atomic writes, refusals before any work, locks, quiet closed pipes,
private temp folders, a closed-off local Dask cluster, honest exit codes."""

from __future__ import annotations

import json
import os
import signal
import stat
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd
import pytest

from experiments.cli import main
from experiments.outputs import FolderLock, RunFolder, write_text, write_with
from experiments.tracks import default_track_path
from planners.errors import OutputError

ROOT = Path(__file__).resolve().parents[2]
TRACK = default_track_path()
PLUGIN = "tests.experiments.plugin_planners"


def one_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


def sweep_config(tmp_path: Path, planner: str = "ompl-rrtconnect", extra: str = "") -> Path:
    cfg = tmp_path / "sweep.toml"
    cfg.write_text(
        f'[bench]\ntracks = ["{TRACK}"]\nseeds = [1]\niterations = 60\n'
        f'plugins = ["{PLUGIN}"]\n{extra}\n[[planners]]\nname = "{planner}"\n'
    )
    return cfg


# ---------------------------------------------------------------- atomic writes


def test_a_write_replaces_the_file_it_never_truncates_it(tmp_path):
    """temp file + rename: the old inode is left whole (a reader holding it sees all of the old
    text) and the new one is complete; a failing writer leaves the old file and no temp."""
    target = tmp_path / "out.txt"
    target.write_text("old content\n")
    old_ino = target.stat().st_ino
    with open(target) as reader:
        write_text(target, "new content\n")
        assert reader.read() == "old content\n"
    assert target.read_text() == "new content\n" and target.stat().st_ino != old_ino

    def broken(tmp: Path) -> None:
        tmp.write_text("half")
        raise RuntimeError("writer died")

    with pytest.raises(RuntimeError):
        write_with(target, broken)
    assert target.read_text() == "new content\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.txt"]


@pytest.mark.integration
def test_a_write_killed_halfway_leaves_the_old_file(tmp_path):
    target = tmp_path / "plan.json"
    target.write_text('{"old": true}\n')
    code = (
        "import os, signal, sys\n"
        "from experiments.outputs import write_with\n"
        "def half(tmp):\n"
        "    tmp.write_text('{\"new\": ')\n"
        "    os.kill(os.getpid(), signal.SIGKILL)\n"
        f"write_with({str(target)!r}, half)\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code],
        cwd=ROOT,
        timeout=60,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    assert proc.returncode == -signal.SIGKILL
    assert json.loads(target.read_text()) == {"old": True}


def test_writes_keep_the_usual_file_mode(tmp_path):
    write_text(tmp_path / "a.txt", "x")
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE((tmp_path / "a.txt").stat().st_mode) == 0o666 & ~umask


# ---------------------------------------------------------------- plan --out


def test_plan_out_refuses_an_existing_file_before_planning(tmp_path, capsys, monkeypatch):
    import planners.race

    def no_planning(*a, **k):
        raise AssertionError("planned although the output was refused")

    monkeypatch.setattr(planners.race, "plan_with", no_planning)
    out = tmp_path / "plan.json"
    out.write_text("mine\n")
    assert main(["plan", "--iterations", "500", "--out", str(out)]) == 2
    line = one_line(capsys)
    assert str(out) in line and "exists" in line and "--force" in line
    assert out.read_text() == "mine\n"


def test_plan_out_force_replaces_through_a_rename(tmp_path):
    out = tmp_path / "plan.json"
    out.write_text("mine\n")
    ino = out.stat().st_ino
    assert main(["plan", "--iterations", "200", "--out", str(out), "--force"]) == 0
    assert json.loads(out.read_text())["planner"] == "biased-rrtstar"
    assert out.stat().st_ino != ino  # a new file renamed over the old: never truncated


@pytest.mark.parametrize(
    "make, needle",
    [
        (lambda p: p.mkdir(), "is a folder"),
        (lambda p: None, "does not exist"),
    ],
)
def test_plan_out_bad_paths_are_one_line(tmp_path, capsys, make, needle):
    out = tmp_path / "x.json"
    make(out)
    target = out if out.is_dir() else tmp_path / "missing" / "x.json"
    assert main(["plan", "--iterations", "50", "--out", str(target)]) == 2
    assert needle in one_line(capsys)


@pytest.mark.integration
def test_plan_into_a_closed_pipe_ends_quietly(tmp_path):
    """`gateplan plan | head -c 10`: the reader went away; no traceback, no second error at exit."""
    r, w = os.pipe()
    os.close(r)  # every write to w now fails with EPIPE
    try:
        proc = subprocess.run(
            [sys.executable, "-m", "experiments.cli", "plan", "--iterations", "50"],
            stdout=w,
            stderr=subprocess.PIPE,
            cwd=ROOT,
            timeout=120,
            env={**os.environ, "PYTHONPATH": str(ROOT)},
        )
    finally:
        os.close(w)
    err = proc.stderr.decode()
    assert "Traceback" not in err and "BrokenPipe" not in err and "Exception" not in err, err
    assert proc.returncode == 1


# ---------------------------------------------------------------- race run folders


def test_race_refuses_an_existing_folder_and_force_leaves_no_stale_file(tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    (out / "top.png").write_text("stale plot of an older run")
    assert main(["race", "--iterations", "300", "--no-plots", "--out", str(out)]) == 2
    line = one_line(capsys)
    assert str(out) in line and "--force" in line
    assert (out / "top.png").read_text() == "stale plot of an older run"

    assert main(["race", "--iterations", "300", "--no-plots", "--out", str(out), "--force"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["flight.json", "plan.json", "states.csv"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # no staging folder left


def test_race_force_never_replaces_a_folder_of_the_users(tmp_path, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("my notes")
    assert main(["race", "--iterations", "300", "--out", str(out), "--force"]) == 2
    assert "notes.txt" in one_line(capsys)
    assert (out / "notes.txt").read_text() == "my notes"


def test_an_interrupted_run_folder_keeps_the_previous_run(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "plan.json").write_text("previous run")
    with (
        pytest.raises(KeyboardInterrupt),
        RunFolder(out, force=True, known={"plan.json"}) as folder,
    ):
        folder.path("plan.json").write_text("half of a new run")
        raise KeyboardInterrupt
    assert (out / "plan.json").read_text() == "previous run"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


# ---------------------------------------------------------------- bench --out


def test_bench_out_onto_a_file_is_one_line(tmp_path, capsys):
    cfg = sweep_config(tmp_path)
    f = tmp_path / "results"
    f.write_text("a file")
    assert main(["bench", str(cfg), "--out", str(f), "--no-progress"]) == 2
    assert "is a file" in one_line(capsys)
    assert main(["bench", str(cfg), "--out", str(f / "sub"), "--no-progress"]) == 2
    assert str(f) in one_line(capsys)  # a path under a file: not a folder, root or not
    assert f.read_text() == "a file"


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_bench_out_in_a_read_only_folder_is_one_line(tmp_path, capsys):
    cfg = sweep_config(tmp_path)
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        assert main(["bench", str(cfg), "--out", str(ro / "sweep"), "--no-progress"]) == 2
        assert "not writable" in one_line(capsys)
    finally:
        ro.chmod(0o700)


def test_bench_out_never_overwrites_a_folder_of_the_users(tmp_path, capsys):
    cfg = sweep_config(tmp_path)
    mine = tmp_path / "analysis"
    mine.mkdir()
    (mine / "report.md").write_text("my report")
    (mine / "runs.csv").write_text("my,table\n")
    assert main(["bench", str(cfg), "--out", str(mine), "--no-progress"]) == 2
    line = one_line(capsys)
    assert "not a sweep folder" in line and "report.md" in line
    assert (mine / "report.md").read_text() == "my report"
    assert sorted(p.name for p in mine.iterdir()) == ["report.md", "runs.csv"]


def test_a_second_sweep_on_a_locked_folder_is_refused(tmp_path, capsys):
    cfg = sweep_config(tmp_path)
    out = tmp_path / "sweep"
    out.mkdir()
    from experiments.bench.storage import LOCK_FILE

    with FolderLock(out, LOCK_FILE):  # a sweep in progress holds this (flock, per open file)
        assert main(["bench", str(cfg), "--out", str(out), "--no-progress"]) == 2
        line = one_line(capsys)
        assert "another gateplan sweep" in line and str(out) in line
        with pytest.raises(OutputError):
            FolderLock(out, LOCK_FILE).acquire()
    assert sorted(p.name for p in out.iterdir()) == [LOCK_FILE]  # nothing else written


@pytest.mark.integration
def test_the_lock_holds_across_processes_and_dies_with_its_holder(tmp_path, capsys):
    from experiments.bench.storage import LOCK_FILE

    cfg = sweep_config(tmp_path)
    out = tmp_path / "sweep"
    out.mkdir()
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys, time\nfrom experiments.outputs import FolderLock\n"
            f"FolderLock({str(out)!r}, {LOCK_FILE!r}).acquire()\nprint('held', flush=True)\n"
            "time.sleep(60)\n",
        ],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    try:
        assert holder.stdout.readline().strip() == "held"
        assert main(["bench", str(cfg), "--out", str(out), "--no-progress"]) == 2
        assert "another gateplan sweep" in one_line(capsys)
    finally:
        holder.kill()
        holder.wait()
    FolderLock(out, LOCK_FILE).acquire().release()  # a killed holder leaves no stale lock


@pytest.mark.integration
def test_a_sweep_where_every_run_fails_exits_4_and_says_why(tmp_path, capsys):
    cfg = sweep_config(tmp_path, "test-raise")
    out = tmp_path / "sweep"
    assert main(["bench", str(cfg), "--out", str(out), "--no-progress"]) == 4
    err = capsys.readouterr().err
    assert "no run succeeded" in err and "planner blew up on purpose" in err
    page = (out / "report.html").read_text()  # the report is still there, readable
    assert "max-width:100%" in page and '<a href="plots/' in page


# ---------------------------------------------------------------- sweep internals


def test_tables_take_integers_beyond_64_bits(tmp_path):
    from experiments.bench.storage import RUN_COLUMNS, frame
    from experiments.outputs import write_table

    rows = [
        {"run_id": "a", "seed": 2**64, "iterations_budget": 10**20},
        {"run_id": "b", "seed": 3, "iterations_budget": None},
    ]
    df = frame(rows, RUN_COLUMNS)
    write_table(df, tmp_path / "runs.parquet")
    back = pd.read_parquet(tmp_path / "runs.parquet")
    assert list(back["seed"]) == [str(2**64), "3"]
    assert frame(rows[1:], RUN_COLUMNS)["seed"].dtype == "Int64"


@pytest.mark.integration
def test_a_huge_run_timeout_is_waited_out_not_an_overflow():
    """select/poll take milliseconds in a C int: 3e6 s overflowed it and every run failed."""
    from experiments.bench.isolation import (
        close_process,
        forkserver_context,
        start_process,
        wait_process,
    )
    from tests.experiments.forkserver_probe import end_with

    p = forkserver_context().Process(target=end_with, args=(3,))
    start_process(p)
    assert wait_process(p, 3e6) == 3
    close_process(p)


def test_the_worker_writes_a_foreign_track_in_a_private_folder(tmp_path, monkeypatch):
    import experiments.tracks
    from experiments.bench.spec import RunSpec
    from experiments.bench.worker import load_spec_track
    from experiments.settings import RaceSettings

    text = Path(TRACK).read_text()
    race = RaceSettings.model_validate({"plan": {"planner": "p", "iterations": 10}})
    spec = RunSpec("r", 0, str(tmp_path / "gone" / "t.toml"), "t", text, "x", race)
    # the path the old code used: a planted symlink there must not be followed
    plant = Path(tempfile.gettempdir()) / "gateplan-track-planted-probe"
    seen = {}
    real = experiments.tracks.load_track

    def spy(path):
        folder = Path(path).parent
        seen["mode"] = stat.S_IMODE(folder.stat().st_mode)
        seen["folder"] = folder
        return real(path)

    monkeypatch.setattr(experiments.tracks, "load_track", spy)
    track = load_spec_track(spec)
    assert track.name and seen["mode"] == 0o700
    assert seen["folder"].name.startswith("gateplan-track-") and seen["folder"] != plant
    assert not seen["folder"].exists()  # removed after loading
    again = {}
    monkeypatch.setattr(
        experiments.tracks,
        "load_track",
        lambda p: again.setdefault("folder", Path(p).parent) and real(p),
    )
    load_spec_track(spec)
    assert again["folder"] != seen["folder"]  # a fresh unpredictable name each time


# ---------------------------------------------------------------- dask


def test_the_local_cluster_is_closed_to_others():
    import urllib.error
    import urllib.request

    from experiments.bench.executors import local_cluster

    cluster = local_cluster(0)
    try:
        assert cluster.scheduler_address.startswith("tls://127.0.0.1:")  # TLS, this host only
        http = cluster.scheduler.http_server
        assert http.address == "127.0.0.1"
        for route in ("/status", "/health", "/info/main/workers.html"):  # no dashboard, no info
            with pytest.raises(urllib.error.HTTPError) as e:
                urllib.request.urlopen(f"http://127.0.0.1:{http.port}{route}", timeout=5)
            assert e.value.code == 404
    finally:
        cluster.close()


@pytest.mark.parametrize(
    "address", ["bogus", "tcp://127.0.0.1:1", "tls://127.0.0.1:1", "ftp://host:1"]
)
def test_a_bad_scheduler_is_one_line_and_exit_2(tmp_path, capsys, address):
    cfg = sweep_config(tmp_path)
    t0 = time.perf_counter()
    code = main(
        [
            "bench",
            str(cfg),
            "--out",
            str(tmp_path / "s"),
            "--executor",
            "dask",
            "--scheduler",
            address,
            "--no-progress",
        ]
    )
    assert code == 2 and time.perf_counter() - t0 < 10
    assert address in one_line(capsys)
    assert not (tmp_path / "s").exists()  # found before any work


def test_tls_files_are_checked_before_any_work(tmp_path, capsys):
    cfg = sweep_config(tmp_path)
    assert (
        main(
            [
                "bench",
                str(cfg),
                "--executor",
                "dask",
                "--scheduler",
                "tls://127.0.0.1:1",
                "--tls-ca",
                str(tmp_path / "ca.pem"),
                "--tls-cert",
                str(tmp_path / "c.pem"),
                "--no-progress",
            ]
        )
        == 2
    )
    assert "--tls-ca" in one_line(capsys)


# ---------------------------------------------------------------- flight summary


def test_a_crashed_flight_is_not_landed():
    """The seed's fixed gain at 6 m/s clips gate 1's bar and leaves the arena; the drone ends
    upright on the floor, which used to read 'landed yes'."""
    from collision.world import World
    from experiments.cli.fly import summary_lines
    from experiments.flight.fly import flight_to_dict, fly_plan
    from experiments.flight.settings import FlightSettings
    from experiments.tracks import load_track
    from planners.problem import Budget
    from planners.race import plan_race

    track = load_track(TRACK)
    world = World.from_track(track)
    plan = plan_race(track, "ompl-rrtconnect", None, 0, Budget(iterations=2000), world=world)
    result = fly_plan(plan, world, FlightSettings(scaling="gain", gain=6.0))
    assert result.collisions and result.crashed and not result.landed
    assert flight_to_dict(result)["landed"] is False
    landed = [ln for ln in summary_lines(result) if ln.strip().startswith("landed")]
    assert landed and "no (crashed)" in landed[0] and "yes" not in landed[0]


# ---------------------------------------------------------------- plots


def test_top_views_colour_paths_and_part_tops_by_height():
    """A path over a pole and one through it look alike from above unless height is shown."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from collision.parts import CylinderPart, track_parts
    from experiments.plots.track import draw_path_height_top, draw_track_top, height_norm
    from experiments.tracks import load_track

    track = load_track(ROOT / "experiments" / "tracks" / "forest.toml")
    pole = next(p for p in track_parts(track, inflated=False) if isinstance(p, CylinderPart))
    norm = height_norm(track)
    fig, ax = plt.subplots()
    draw_track_top(ax, track, inflated=False, heights=norm)
    x, y = pole.xy
    over = np.array([[x - 0.5, y, pole.z_high + 0.5], [x + 0.5, y, pole.z_high + 0.5]])
    through = over - [0, 0, pole.z_high]
    lc_over = draw_path_height_top(ax, over, norm)
    lc_through = draw_path_height_top(ax, through, norm)
    c_over, c_through = (
        lc_over.to_rgba(lc_over.get_array())[0],
        lc_through.to_rgba(lc_through.get_array())[0],
    )
    assert not np.allclose(c_over, c_through)
    cmap = matplotlib.colormaps["viridis"]
    pole_face = [
        patch.get_facecolor()
        for patch in ax.patches
        if np.allclose(getattr(patch, "center", (np.nan, np.nan)), pole.xy)
    ]
    assert pole_face and np.allclose(pole_face[-1][:3], cmap(norm(pole.z_high))[:3])
    plt.close(fig)


def test_plan_progress_bar_on_stderr_only_when_asked_or_on_a_terminal(tmp_path, capsys):
    out = tmp_path / "p.json"
    assert main(["plan", "--time-limit", "0.15", "--out", str(out)]) == 0
    assert "planning" not in capsys.readouterr().err  # not a terminal, not asked: no bar
    assert main(["plan", "--time-limit", "0.15", "--out", str(out), "--force", "--progress"]) == 0
    captured = capsys.readouterr()
    assert "planning 5 legs" in captured.err and "of at most 0.8 s" in captured.err
    assert "planning" not in captured.out


def test_tls_options_build_a_security_that_requires_encryption(tmp_path):
    from experiments.bench.executors import tls_security

    for name in ("ca.pem", "cert.pem"):
        (tmp_path / name).write_text("PEM")
    assert tls_security(None, None, None) is None
    sec = tls_security(str(tmp_path / "ca.pem"), str(tmp_path / "cert.pem"), None)
    assert sec.require_encryption and sec.tls_ca_file == str(tmp_path / "ca.pem")
    assert sec.tls_client_cert == str(tmp_path / "cert.pem")


# ---------------------------------------------------------------- repository


@pytest.mark.integration
def test_gitignore_covers_what_the_quick_start_writes():
    written = [
        "runs/race-aer1217-course-biased-rrtstar-seed0/plan.json",
        "bench-quick/runs.csv",
        "plan.json",
        "race.gif",
        "race.mp4",
        "planners/__pycache__/x.nbi",
        ".pytest_cache/v",
        ".hypothesis/examples",
        "gateplan.egg-info/PKG-INFO",
        "runs/.run.new-ab12cd/plan.json",
        ".plan.json.0a1b2c3d.tmp",
    ]
    proc = subprocess.run(
        ["git", "check-ignore", "--no-index", "--verbose", *written],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    ignored = {line.split("\t")[-1] for line in proc.stdout.splitlines()}
    assert ignored == set(written), set(written) - ignored


def test_the_license_is_mit_and_ships_with_the_package():
    import tomllib

    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("MIT License") and "WITHOUT WARRANTY OF ANY KIND" in text
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert meta["project"]["license"] == {"text": "MIT"}
    assert meta["tool"]["setuptools"]["license-files"] == ["LICENSE"]
