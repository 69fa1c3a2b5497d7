"""OMPL benchmark logs from the sweep's tables, and the SQLite database built from them by the
wheel's own `ompl_benchmark_statistics`, so the results open in Planner Arena.

One log per leg experiment (track x leg: the same start, goal and budget for every planner) and
one per track for the whole race. What the parser (ompl/_benchmark_statistics.py) requires:
- the experiment name is the LAST whitespace-separated token of "Experiment ...": no spaces;
- experiment properties are "name TYPE = value" with a one-word name;
- run values are "v; v; ...; " (each followed by "; "), "" / nan / inf become NULL;
- progress lines are "v,v,...,;v,v,...,;" per run, one line per run in run order, and the
  progress table's key is (runid, time): a repeated time is dropped, so times are made unique.

Planner Arena (`plannerarena`, `gateplan arena`) draws a leg's Progress tab with plotnine's
`geom_smooth(method="loess", span=0.1)` (scikit-misc's loess, degree 2) over every row of a
planner pooled across seeds. That fit needs about 40 points with distinct times: with fewer it
raises ("svddc failed in l2fit", "near singularities") or, under ~10 points, segfaults and takes
the Arena's server down. Our planners record 64-127 rows per run (see `planners.rrtstar_core`),
so an anytime planner's leg always has enough; a planner that stops at its first solution
(RRTConnect, KPIECE, FMT*) or a trivial leg (straight line free: every planner stops at once)
has a handful. Those planner x leg groups keep their rows in progress.parquet and are left out
of the database's progress table (`arena_smoothable`), the report says which; every other row
is the same in both.

No experiment properties: the Arena shows them as "Problem parameters" and its Progress tab
filters the progress rows by them after a join that drops those columns, so any property made
that tab fail in the browser ("unable to find column ..."; plannerarena 1.0.1). What a leg is
(its index, count, budget, whether it is trivial) is in the experiment's name and setup text.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import platform
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from experiments.bench.conditions import cpu_model
from experiments.names import slug
from experiments.outputs import replacing, write_json, write_text
from planners.finite import finite

LEG_RUN_PROPERTIES = [  # (name in the log, sqlite type, legs column or callable)
    ("time", "REAL", "time_s"),
    ("solved", "BOOLEAN", "solved"),
    ("best cost", "REAL", "length"),
    ("solution length", "REAL", "length"),
    ("time to first solution", "REAL", "first_solution_s"),
    ("iterations", "INTEGER", "iterations"),
    ("collision checks", "INTEGER", "collision_checks"),
    ("graph states", "INTEGER", "nodes"),
    ("seed", "INTEGER", "seed"),
    ("crashed", "BOOLEAN", "crashed"),
]
# a race row has the same figures summed over its legs (its time is the planning time), plus
# the flight's
RACE_RUN_PROPERTIES = [
    ("time", "REAL", "planning_time_s"),
    *LEG_RUN_PROPERTIES[1:],
    ("flight success", "BOOLEAN", "flight_success"),
    ("lap time", "REAL", "lap_time_s"),
    ("max tracking error", "REAL", "max_tracking_error_m"),
    ("min clearance", "REAL", "min_clearance_m"),
]
PROGRESS_PROPERTIES = [("time", "REAL"), ("iterations", "INTEGER"), ("best cost", "REAL")]
ARENA_MIN_ROWS = 50  # solved progress rows (pooled over seeds) the Arena's loess needs, + margin


def arena_smoothable(samples: list[pd.DataFrame]) -> bool:
    """Whether Planner Arena's loess (span 0.1) can smooth these runs' rows pooled: at least
    ARENA_MIN_ROWS rows with a finite best cost, at that many distinct times."""
    if not samples:
        return False
    rows = pd.concat(samples)
    cost = pd.to_numeric(rows["best_cost"], errors="coerce")
    solved = rows[np.isfinite(cost.to_numpy(float))]
    return len(solved) >= ARENA_MIN_ROWS and solved["time_s"].nunique() >= ARENA_MIN_ROWS


token = slug  # a name as OMPL's log format and a file name take it


def fmt(value, kind: str) -> str:
    if finite(value) is None:
        return ""
    try:
        if pd.isna(value):
            return ""
    except (TypeError, ValueError):
        pass
    if kind == "BOOLEAN":
        return "1" if bool(value) else "0"
    if kind == "INTEGER":
        return str(int(value))
    return repr(float(value))


def progress_line(samples: pd.DataFrame) -> str:
    """One run's samples; times made strictly increasing (the table's key is runid, time)."""
    parts, last = [], -math.inf
    for t, it, cost in samples[["time_s", "iterations", "best_cost"]].itertuples(index=False):
        t = float(t)
        if t <= last:
            t = math.nextafter(last, math.inf)
        last = t
        vals = (fmt(t, "REAL"), fmt(it, "INTEGER"), fmt(cost, "REAL"))
        parts.append("".join(v + "," for v in vals) + ";")
    return "".join(parts)


def write_log(
    path: Path,
    name: str,
    setup: str,
    seed: int,
    time_limit: float,
    total_time: float,
    exp_props: list[tuple[str, str, str]],
    planners: list[dict],
) -> None:
    """One experiment. `planners`: dicts with label, settings (list of "k = v"), properties
    [(name, type)], rows (list of value lists), and progress (list of lines) or None."""
    lines = [f"gateplan version {_version()}", f"Experiment {token(name)}"]
    if exp_props:
        lines.append(f"{len(exp_props)} experiment properties")
        lines += [f"{n} {t} = {v}" for n, t, v in exp_props]
    lines += [
        f"Running on {token(platform.node())}",
        f"Starting at {_dt.datetime.now().strftime('%Y-%m-%d %H:%M:%S')}",
        "<<<|",
        *[ln for ln in setup.splitlines() if not ln.startswith("|>>>")],
        "|>>>",
        "<<<|",
        cpu_model(),
        "|>>>",
        f"{int(seed)} is the random seed",
        f"{float(time_limit)!r} seconds per run",
        "0.0 MB per run",
        f"{max(len(p['rows']) for p in planners)} runs per planner",
        f"{float(total_time)!r} seconds spent to collect the data",
        f"{len(planners)} planners",
    ]
    for p in planners:
        lines.append(p["label"])
        lines.append(f"{len(p['settings'])} common properties")
        lines += p["settings"]
        lines.append(f"{len(p['properties'])} properties for each run")
        lines += [f"{n} {t}" for n, t in p["properties"]]
        lines.append(f"{len(p['rows'])} runs")
        lines += ["".join(v + "; " for v in row) for row in p["rows"]]
        if p.get("progress") is not None:
            lines.append(f"{len(PROGRESS_PROPERTIES)} progress properties for each run")
            lines += [f"{n} {t}" for n, t in PROGRESS_PROPERTIES]
            lines.append(f"{len(p['progress'])} runs")
            lines += p["progress"]
        lines.append(".")
    write_text(path, "\n".join(lines) + "\n")


def _version() -> str:
    try:
        from importlib.metadata import version

        return version("gateplan")
    except Exception:
        return "0.0.0"


def planner_settings(run: pd.Series) -> list[str]:
    params = json.loads(run["params"]) if isinstance(run["params"], str) else {}
    out = [f"planner = {run['planner']}"]
    out += [
        f"{k} = {json.dumps(v) if not isinstance(v, str) else v}" for k, v in sorted(params.items())
    ]
    return out


def _row(values: dict, props) -> list[str]:
    return [fmt(values.get(col), kind) for _, kind, col in props]


def leg_is_trivial(leg_rows: pd.DataFrame) -> bool:
    """A leg is trivial when every run found its straight segment free (see planners.warmup)."""
    if "trivial" not in leg_rows or leg_rows.empty:
        return False
    return bool(leg_rows["trivial"].astype("boolean").fillna(False).all())


def experiment_name(track: str, leg: int, row, trivial: bool) -> str:
    """A leg's experiment: track.legN.FROM.to.TO, with .trivial when its straight line is free."""
    name = f"{track}.leg{leg}.{row['from']}.to.{row['to']}"
    return f"{name}.trivial" if trivial else name


def write_logs(
    runs: pd.DataFrame,
    legs: pd.DataFrame,
    progress: pd.DataFrame,
    folder: str | Path,
    left_out: list[tuple[str, str]] | None = None,
) -> list[Path]:
    """Every experiment's log in `folder`; returns their paths (legs first, then races).
    `left_out` collects (experiment, planner label) whose progress the database leaves out."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    for old in folder.glob("*.log"):
        old.unlink()
    written: list[Path] = []
    if runs.empty:
        return written
    prog_by = {
        k: g.sort_values("time_s", kind="stable")
        for k, g in progress.groupby(["run_id", "leg"], sort=False)
    }
    legs_by = {k: g for k, g in legs.groupby(["run_id", "leg"], sort=False)}
    for track, truns in runs.groupby("track", sort=False):
        truns = truns.sort_values("index")
        labels = list(dict.fromkeys(truns["label"]))
        tlegs = legs[legs["track"] == track]
        leg_ids = sorted(set(tlegs["leg"].astype(int)))
        seed0 = int(truns["seed"].min())
        budget = truns.iloc[0]
        time_limit = budget["time_limit_budget"]
        time_limit = float(time_limit) if pd.notna(time_limit) else 0.0
        for leg in leg_ids:
            ex = tlegs[tlegs["leg"] == leg].iloc[0]
            trivial = leg_is_trivial(tlegs[tlegs["leg"] == leg])
            name = experiment_name(track, leg, ex, trivial)
            planners, total = [], 0.0
            for label in labels:
                rows, prog, samples = [], [], []
                lruns = truns[truns["label"] == label]
                for run in lruns.itertuples(index=False):
                    run = run._asdict()
                    g = legs_by.get((run["run_id"], leg))
                    if g is None:  # the run crashed or stopped before this leg
                        vals = {
                            "seed": run["seed"],
                            "solved": False,
                            "crashed": run["status"] != "ok",
                        }
                        prog.append("")
                    else:
                        vals = g.iloc[0].to_dict()
                        vals["crashed"] = False
                        total += float(vals["time_s"]) if pd.notna(vals["time_s"]) else 0.0
                        pg = prog_by.get((run["run_id"], leg))
                        prog.append(progress_line(pg) if pg is not None else "")
                        if pg is not None:
                            samples.append(pg)
                    rows.append(_row(vals, LEG_RUN_PROPERTIES))
                smooth = arena_smoothable(samples)
                if not smooth and left_out is not None:
                    left_out.append((token(name), label))
                planners.append(
                    {
                        "label": label,
                        "settings": planner_settings(lruns.iloc[0]),
                        "properties": [(n, t) for n, t, _ in LEG_RUN_PROPERTIES],
                        "rows": rows,
                        "progress": prog if smooth else None,
                    }
                )
            setup = (
                f"track {track} ({budget['track_path']})\nleg {leg} of {len(leg_ids)}: "
                f"{ex['from']} -> {ex['to']}"
                + (" (trivial: its straight line is free)" if trivial else "")
                + f"\nbudget per leg: iterations {budget['iterations_budget']}, "
                f"time limit {budget['time_limit_budget']}"
            )
            path = folder / f"{token(track)}.leg{leg}.log"
            write_log(
                path,
                name,
                setup,
                seed0,
                time_limit,
                total,
                [],  # no experiment properties: see the module docstring
                planners,
            )
            written.append(path)
    for track, truns in runs.groupby("track", sort=False):
        truns = truns.sort_values("index")
        planners = []
        for label in dict.fromkeys(truns["label"]):
            lruns = truns[truns["label"] == label]
            rows = []
            for run in lruns.itertuples(index=False):
                vals = run._asdict()
                vals["crashed"] = vals["status"] != "ok"
                if vals["crashed"]:
                    vals = {"seed": vals["seed"], "solved": False, "crashed": True}
                rows.append(_row(vals, RACE_RUN_PROPERTIES))
            planners.append(
                {
                    "label": label,
                    "settings": planner_settings(lruns.iloc[0]),
                    "properties": [(n, t) for n, t, _ in RACE_RUN_PROPERTIES],
                    "rows": rows,
                    "progress": None,
                }
            )
        first = truns.iloc[0]
        tl = float(first["time_limit_budget"]) if pd.notna(first["time_limit_budget"]) else 0.0
        total = float(truns["planning_time_s"].fillna(0).sum())
        path = folder / f"{token(track)}.race.log"
        write_log(
            path,
            f"{track}.race",
            f"track {track} ({first['track_path']}): whole race",
            int(truns["seed"].min()),
            tl,
            total,
            [],
            planners,
        )
        written.append(path)
    return written


def statistics_command() -> list[str]:
    """The wheel's console script next to this interpreter, else the module it runs."""
    exe = Path(sys.executable).parent / "ompl_benchmark_statistics"
    if exe.exists():
        return [str(exe)]
    found = shutil.which("ompl_benchmark_statistics")
    return [found] if found else [sys.executable, "-m", "ompl.ompl_benchmark_statistics"]


def build_database(logs: list[Path], db_path: str | Path) -> str:
    """`ompl_benchmark_statistics -d DB LOG...`: a fresh database with the views computed,
    built in a temp file (the tool appends to an existing one) and renamed over DB."""
    with replacing(db_path) as tmp:
        proc = subprocess.run(
            [*statistics_command(), "-d", str(tmp), *map(str, logs)],
            capture_output=True,
            text=True,
            check=False,
        )
        if proc.returncode != 0:
            tail = (proc.stderr or proc.stdout).strip().splitlines()[-1:] or ["no output"]
            raise RuntimeError(f"ompl_benchmark_statistics failed: {tail[0]}")
    return proc.stdout


def write_database(out: str | Path) -> Path | None:
    """The OMPL logs in OUT/ompl/ and OUT/ompl.db from the consolidated tables."""
    from experiments.bench.storage import load_results

    out = Path(out)
    runs, legs, progress = load_results(out)
    left_out: list[tuple[str, str]] = []
    logs = write_logs(runs, legs, progress, out / "ompl", left_out)
    if not logs:
        return None
    text = build_database(logs, out / "ompl.db")
    write_text(out / "ompl" / "statistics.txt", text)
    write_json(
        out / "ompl" / LEFT_OUT_FILE,
        [{"experiment": e, "planner": p} for e, p in left_out],
        indent=None,
    )
    return out / "ompl.db"


LEFT_OUT_FILE = "progress_left_out.json"  # planner x leg groups without progress in ompl.db


def progress_left_out(out: str | Path) -> list[dict]:
    """The (experiment, planner) groups whose progress the database leaves out (see above)."""
    p = Path(out) / "ompl" / LEFT_OUT_FILE
    try:
        return json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return []
