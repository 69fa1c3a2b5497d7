"""Fair comparisons (issue 17): a sweep times what the planner does, records its conditions,
flags trivial legs, and writes progress the real Planner Arena draws (`gateplan arena`).

The sweep runs every run in a fresh process (the forkserver), so one-time costs (loading the
compiled code, OMPL's first set-up) would land on leg 0 of every run without the warm-up. The
track's first five legs are translated copies of one another (tests/experiments/congruent.toml),
so leg 0 must take about what its copies take, for every planner.
"""

from __future__ import annotations

import json
import math
import os
import socket
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from experiments.bench.conditions import CONDITIONS_FILE, noisy_note
from experiments.bench.ompl_log import ARENA_MIN_ROWS, progress_left_out
from experiments.cli import main
from experiments.palette import SHIPPED_ORDER
from planners.registry import available_planner_names

ROOT = Path(__file__).resolve().parents[2]
CONGRUENT = Path(__file__).with_name("congruent.toml")
SEEDS = 9
ITER = 100
CONGRUENT_LEGS = [0, 1, 2, 3, 4]  # leg 5 (last gate -> goal) is a free straight line
ANYTIME = [
    "biased-rrtstar",
    "ompl-rrtstar",
    "ompl-informedrrtstar",
    "ompl-sorrtstar",
    "ompl-bitstar",
    "ompl-prm",
    "ompl-prmstar",
]


STRAIGHT_TRACK = """
name = "straight"
[arena]
low = [-3.0, -3.0, 0.0]
high = [3.0, 3.0, 2.0]
[start]
pos = [-2.5, 0.0, 0.03]
[[gates]]
id = 1
pos = [-1.0, 0.0]
yaw = 0.0
type = "tall"
[[gates]]
id = 2
pos = [1.0, 0.0]
yaw = 0.0
type = "tall"
"""


def config(tmp: Path, tracks: list[str], planners: list[str], seeds: int, its: int) -> Path:
    text = "[bench]\ntracks = [" + ", ".join(f'"{t}"' for t in tracks) + "]\n"
    text += f"seeds = {seeds}\niterations = {its}\nfly = false\n"
    text += "".join(f'\n[[planners]]\nname = "{p}"\n' for p in planners)
    path = tmp / "fair.toml"
    path.write_text(text)
    return path


def shipped_planners() -> list[str]:
    """Every available shipped planner (not the plugins other tests may have registered)."""
    return [n for n in available_planner_names() if n in SHIPPED_ORDER]


@pytest.fixture(scope="module")
def sweep(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("fair")
    cfg = config(tmp, [str(CONGRUENT)], shipped_planners(), SEEDS, ITER)
    out = tmp / "out"
    assert main(["bench", str(cfg), "--out", str(out), "--workers", "1", "--no-progress"]) == 0
    return out


def test_leg0_takes_what_its_congruent_copies_take_for_every_planner(sweep):
    runs = pd.read_parquet(sweep / "runs.parquet")
    legs = pd.read_parquet(sweep / "legs.parquet")
    assert (runs["status"] == "ok").all()
    # every run paid its process's one-time costs apart, before its clock started
    assert (runs["warmup_s"] > 0).all()
    per_run = legs.groupby("run_id")["time_s"].sum()
    assert np.allclose(runs.set_index("run_id")["planning_time_s"], per_run.loc[runs["run_id"]])
    # On a host whose load exceeds its cores (the sweep's own `noisy` flag) runs are preempted
    # for ~20 ms at random, and some planners' legs are bimodal (a garbage collection lands on
    # a leg or not), which swamps a median of 1 ms legs over a few seeds. The fastest of each
    # (leg 0 over seeds, its copies over seeds) is unmoved by that and still carries a one-time
    # cost, which every leg 0 would pay. Without the noise the medians are held to 2x too.
    # The fastest is taken over as many samples on both sides (each copy's fastest over the
    # seeds, their median): the fastest of all copies pooled is the least of 5x the samples,
    # lower by sample size alone (bkpiece1 read 2.05x that way on an idle machine).
    noisy = json.loads((sweep / CONDITIONS_FILE).read_text())["noisy"]
    stats = ("fastest",) if noisy else ("median", "fastest")
    bad = {}
    for planner, g in legs.groupby("planner"):
        t0 = g.loc[g["leg"] == 0, "time_s"].to_numpy(float)
        copies = g[g["leg"].isin(CONGRUENT_LEGS[1:])]
        for stat in stats:
            if stat == "median":
                ratio = np.median(t0) / np.median(copies["time_s"].to_numpy(float))
            else:
                ratio = t0.min() / float(copies.groupby("leg")["time_s"].min().median())
            if not ratio <= 2.0:
                bad[(planner, stat)] = round(float(ratio), 2)
    assert set(legs["planner"]) == set(shipped_planners()) and len(set(legs["planner"])) >= 13
    table = legs.pivot_table(index="planner", columns="leg", values="time_s", aggfunc="median")
    assert not bad, f"leg 0 / its congruent copies: {bad}\nmedian ms:\n{(table * 1e3).round(2)}"


def test_trivial_legs_are_flagged_in_tables_database_and_report(sweep):
    legs = pd.read_parquet(sweep / "legs.parquet")
    flags = legs.groupby("leg")["trivial"].all().to_dict()
    assert flags == {0: False, 1: False, 2: False, 3: False, 4: False, 5: True}
    con = sqlite3.connect(sweep / "ompl.db")
    names = [r[0] for r in con.execute("SELECT name FROM experiments ORDER BY id")]
    assert names[5] == "congruent.leg5.gate-5.to.goal.trivial"
    assert not any(n.endswith(".trivial") for n in names[:5])
    setup = dict(con.execute("SELECT name, setup FROM experiments"))
    assert "(trivial: its straight line is free)" in setup[names[5]]
    assert "trivial" not in setup[names[0]]
    md = (sweep / "report.md").read_text()
    assert "1 of 6 legs are trivial" in md and "Trivial legs (straight line free): [5]" in md
    assert "Non-trivial legs only:" in md


def test_conditions_are_written_for_the_service_and_in_the_report(sweep):
    cond = json.loads((sweep / CONDITIONS_FILE).read_text())
    assert set(cond) == {
        "cpu",
        "cores",
        "load_start",
        "load_end",
        "workers",
        "versions",
        "budgets",
        "noisy",
        "note",
    }
    assert isinstance(cond["cpu"], str) and cond["cpu"]
    assert cond["cores"] == os.cpu_count() and cond["workers"] == 1
    assert isinstance(cond["load_start"], float) and isinstance(cond["load_end"], float)
    assert set(cond["versions"]) == {"gateplan", "ompl", "numba", "python"}
    assert cond["budgets"] == {"iterations": ITER, "time_limit": None, "seeds": SEEDS}
    assert cond["noisy"] == (cond["load_start"] > cond["cores"]) and isinstance(cond["note"], str)
    md = (sweep / "report.md").read_text()
    assert f"Conditions: {cond['cpu']}, {cond['cores']} cores" in md
    assert f"ompl {cond['versions']['ompl']}" in md and "1 workers" in md


def test_a_sweep_started_on_a_loaded_machine_says_so_once(tmp_path, monkeypatch, capsys):
    cores = os.cpu_count() or 1
    assert noisy_note(cores - 0.5, cores) == ""
    monkeypatch.setattr(os, "getloadavg", lambda: (cores + 3.0, 0.0, 0.0))
    straight = tmp_path / "straight.toml"  # two gates in a row, no poles: every leg is trivial
    straight.write_text(STRAIGHT_TRACK)

    cfg = config(tmp_path, [str(straight)], ["biased-rrtstar"], 1, 20)
    out = tmp_path / "out"
    assert main(["bench", str(cfg), "--out", str(out), "--no-progress"]) == 0
    err = capsys.readouterr().err
    assert err.count("timings will be noisy") == 1
    cond = json.loads((out / CONDITIONS_FILE).read_text())
    assert cond["noisy"] and "timings will be noisy" in cond["note"]
    md = (out / "report.md").read_text()
    assert "timings will be noisy" in md
    # and every leg of this track is a straight line: the report says so first
    assert md.splitlines()[2].startswith("**Every leg of this sweep is trivial**")


@pytest.mark.parametrize("planner", ANYTIME)
def test_anytime_planners_record_progress_on_a_fixed_schedule(planner):
    from experiments.tracks import load_track
    from planners.race import plan_race

    budget = 400
    plan = plan_race(load_track(CONGRUENT), planner, seed=1, iterations=budget)
    for leg in CONGRUENT_LEGS:
        res = plan.results[leg]
        rows = np.array(res.progress, dtype=float)
        assert res.time_s <= 0.001 or len(rows) >= 20, (leg, len(rows))
        its = rows[:, 1]
        assert its[0] == 0 and its[-1] == res.iterations and (np.diff(its) >= 0).all()
        assert np.diff(its).max() <= budget / 50, (leg, np.diff(its).max())
        cost = rows[:, 2]
        finite = cost[np.isfinite(cost)]
        assert (np.diff(finite) <= 1e-12).all()  # the best cost never rises
        if res.solved:
            assert math.isclose(finite[-1], res.length, rel_tol=1e-9)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def need_arena() -> None:
    try:
        import plannerarena  # noqa: F401
        import websockets  # noqa: F401
    except ImportError:
        if os.environ.get("CI") == "true":
            pytest.fail("CI: plannerarena is in the test extra and must be installed")
        pytest.skip("plannerarena not installed (pip install 'gateplan[arena]')")


def start_arena(target: Path, port: int) -> tuple[subprocess.Popen, str]:
    """`gateplan arena TARGET --port PORT` as a user runs it; returns it and its URL."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(
        [sys.executable, "-W", "ignore", "-m", "experiments.cli", "arena", str(target)]
        + ["--port", str(port)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
    )
    line = proc.stdout.readline()
    assert line.startswith("Planner Arena: http://127.0.0.1:"), line
    url = line.split()[2]
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:  # the URL is printed just before uvicorn binds
        try:
            socket.create_connection(("127.0.0.1", port), timeout=1).close()
            break
        except OSError:
            assert proc.poll() is None, proc.stdout.read()
            time.sleep(0.2)
    return proc, url


def test_planner_arena_draws_the_progress_plot_of_every_experiment(sweep):
    """The real Arena's own server code (its database reader, its join, plotnine's loess)
    draws the Progress tab of every leg experiment, for both progress attributes, and
    survives all of them (a loess segfault would take the server down)."""
    need_arena()
    from tests.experiments.arena_client import experiment_parameters, progress_plots

    con = sqlite3.connect(sweep / "ompl.db")
    exps = [r[0] for r in con.execute("SELECT name FROM experiments ORDER BY id")]
    version = con.execute("SELECT version FROM experiments").fetchone()[0]
    planners = [r[0] for r in con.execute("SELECT name FROM plannerConfigs ORDER BY id")]
    attrs = [r[1].replace("_", " ") for r in con.execute("PRAGMA table_info(progress)")][2:]
    assert attrs == ["iterations", "best cost"]
    # the database holds progress for the planners whose best cost improves during a run on
    # every congruent leg (PRM/PRM* know theirs only at the end, FMT* solves one batch)
    drawn = set(
        con.execute(
            "SELECT DISTINCT e.name, p.name FROM progress g JOIN runs r ON g.runid = r.id "
            "JOIN experiments e ON r.experimentid = e.id JOIN plannerConfigs p "
            "ON r.plannerid = p.id"
        )
    )
    for leg in CONGRUENT_LEGS:
        for p in ("biased-rrtstar", "ompl-bitstar"):
            assert (exps[leg], p) in drawn
    left = {(d["experiment"], d["planner"]) for d in progress_left_out(sweep)}
    assert not drawn & left and ("congruent.leg5.gate-5.to.goal.trivial", "biased-rrtstar") in left
    params = experiment_parameters(sweep / "ompl.db")  # the page sends its parameter selects
    proc, url = start_arena(sweep, free_port())
    try:
        results = progress_plots(
            url, [(e, a, version, planners) for e in exps for a in attrs], 120, params
        )
        assert proc.poll() is None, "the Arena's server died"
    finally:
        proc.terminate()
        proc.wait(timeout=30)
    for exp, attr, (kind, detail) in results:
        has = any(e == exp for e, _ in drawn)
        if has:
            assert kind == "ok", (exp, attr, kind, detail)
        else:  # the race (no progress): the Arena draws nothing, without an error
            assert kind == "none", (exp, attr, kind, detail)
    assert sum(k == "ok" for _, _, (k, _) in results) >= 2 * len(CONGRUENT_LEGS)


def test_database_progress_rows_are_the_parquet_rows_of_the_groups_kept(sweep):
    progress = pd.read_parquet(sweep / "progress.parquet")
    runs = pd.read_parquet(sweep / "runs.parquet")
    con = sqlite3.connect(sweep / "ompl.db")
    db = pd.read_sql_query(
        "SELECT e.name AS exp, p.name AS label, r.seed, g.iterations, g.best_cost "
        "FROM progress g JOIN runs r ON g.runid = r.id JOIN experiments e "
        "ON r.experimentid = e.id JOIN plannerConfigs p ON r.plannerid = p.id",
        con,
    )
    assert len(db) > 0
    for (exp, label), g in db.groupby(["exp", "label"]):
        leg = int(exp.split(".leg")[1].split(".")[0])
        mine = progress[(progress["label"] == label) & (progress["leg"] == leg)]
        assert len(mine) == len(g) and int(mine["best_cost"].notna().sum()) >= ARENA_MIN_ROWS
        assert sorted(mine["iterations"]) == sorted(g["iterations"])
    assert set(runs["planner"]) >= set(db["label"])


def test_arena_refuses_bad_input_in_one_line(tmp_path, capsys, sweep):
    need_arena()
    foreign = tmp_path / "other.db"
    con = sqlite3.connect(foreign)
    con.execute("CREATE TABLE t (x)")
    con.commit()
    con.close()
    text = tmp_path / "notes.db"
    text.write_text("hello")
    cases = [
        ([str(tmp_path)], "no ompl.db in this folder"),
        ([str(tmp_path / "nowhere")], "no such folder or database"),
        ([str(foreign)], "not an OMPL benchmark database"),
        ([str(text)], "not a SQLite database"),
        ([str(sweep), "--port", "0"], "--port: expected 1..65535"),
    ]
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        cases.append(([str(sweep), "--port", str(busy.getsockname()[1])], "in use"))
        for argv, message in cases:
            assert main(["arena", *argv]) == 2, argv
            err = capsys.readouterr().err.strip().splitlines()
            assert len(err) == 1 and message in err[0], (argv, err)


def test_race_reports_the_warmup_as_its_own_stage_in_a_fresh_process():
    code = (
        "from experiments.pipeline import race\n"
        "from experiments.tracks import load_track\n"
        f"r = race(load_track({str(CONGRUENT)!r}), until='plan', iterations=100,"
        " planner='ompl-rrtconnect')\n"
        "print([s.name for s in r.stages], r.stages[0].seconds == r.plan.warmup_s,"
        " r.plan.to_dict()['warmup_s'] > 0, [l['trivial'] for l in r.plan.to_dict()['legs']])\n"
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True
    )
    assert out.stdout.strip() == (
        "['warmup', 'plan'] True True [False, False, False, False, False, True]"
    )


def test_report_plots_take_each_planners_colour_from_its_name():
    from experiments.palette import planner_color
    from experiments.plots.race import _style
    from experiments.plots.sweep import config_colors

    names = {"ours": "biased-rrtstar", "connect": "ompl-rrtconnect", "rrt": "ompl-rrt"}
    colors = config_colors(list(names), names)
    assert colors == {lab: planner_color(n) for lab, n in names.items()}
    assert len(set(colors.values())) == 3
    # two configs of one planner: each keeps a colour of its own
    two = config_colors(["a", "b"], {"a": "ompl-rrtstar", "b": "ompl-rrtstar"})
    assert two["a"] != two["b"]
    assert _style("plan", "ompl-rrt")["color"] == planner_color("ompl-rrt")


def test_arena_without_the_extra_says_how_to_get_it(tmp_path, capsys, monkeypatch, sweep):
    monkeypatch.setitem(sys.modules, "plannerarena", None)  # as if not installed
    monkeypatch.setitem(sys.modules, "plannerarena.app", None)
    assert main(["arena", str(sweep), "--port", str(free_port())]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        "gateplan arena: Planner Arena is not installed; get it with: pip install 'gateplan[arena]'"
    ]
