"""What a job's folder says, as plain JSON: its summary (one row per track x planner config,
never pooled over tracks: a planner fast on one track and slow on another is two rows), its
runs and legs, and the sweep's measured conditions (`conditions.json`, when the sweep wrote
one: machine, load, versions, budgets and whether the timings were noisy).
"""

from __future__ import annotations

import json
import math
import statistics
from pathlib import Path

from planners.finite import finite

RUN_KEYS_HIDDEN = ("track_path",)  # a server path: never in an answer
__all__ = ["finite", "summarize", "conditions", "job_results"]


def _median(values: list) -> float | None:
    vals = [float(v) for v in values if isinstance(v, int | float) and math.isfinite(v)]
    return statistics.median(vals) if vals else None


def summarize(runs: list[dict], legs: list[dict] = ()) -> list[dict]:
    """One row per (track, planner config): runs, solved, solved %, median length and planning
    time over solved runs, and where present flights, warm-up time and trivial legs."""
    rows: dict[tuple[str, str], dict] = {}
    for r in runs:
        key = (str(r.get("track", "")), str(r.get("label", "")))
        row = rows.setdefault(key, {"runs": [], "legs": []})
        row["runs"].append(r)
    for leg in legs:
        key = (str(leg.get("track", "")), str(leg.get("label", "")))
        if key in rows:
            rows[key]["legs"].append(leg)
    out = []
    for (track, label), row in rows.items():
        rs = row["runs"]
        solved = [r for r in rs if r.get("solved")]
        item = {
            "track": track,
            "label": label,
            "planner": rs[0].get("planner", label),
            "runs": len(rs),
            "solved": len(solved),
            "solved_pct": 100.0 * len(solved) / len(rs),
            "median_length": _median([r.get("length") for r in solved]),
            "median_time_s": _median([r.get("planning_time_s") for r in rs]),
        }
        flown = [r for r in rs if r.get("flown")]
        if flown:
            item["flights"] = len(flown)
            item["flight_success"] = sum(bool(r.get("flight_success")) for r in flown)
            item["median_lap_s"] = _median([r.get("lap_time_s") for r in flown])
            # lsy's clock: from the first control step on the ground to the last gate
            item["median_race_time_s"] = _median([r.get("race_time_s") for r in flown])
        if any("warmup_s" in r for r in rs):
            item["median_warmup_s"] = _median([r.get("warmup_s") for r in rs])
        if any("trivial" in leg for leg in row["legs"]):
            item["trivial_legs"] = sum(bool(leg.get("trivial")) for leg in row["legs"])
        out.append(item)
    return out


def conditions(out: Path) -> dict | None:
    """The sweep's `conditions.json` (if it wrote one), as far as it is an object."""
    try:
        data = json.loads((out / "conditions.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return finite(data) if isinstance(data, dict) else None


def _run_row(run: dict) -> dict:
    row = {k: v for k, v in run.items() if k not in RUN_KEYS_HIDDEN}
    for key in ("waypoints", "flown_path"):  # JSON text in the tables: lists in the answer
        if isinstance(row.get(key), str):
            try:
                row[key] = json.loads(row[key])
            except ValueError:
                pass
    return row


def sweep_records(out: Path) -> tuple[list[dict], list[dict]]:
    from experiments.bench.storage import RunStore

    store = RunStore(out)
    records = store.records() if store.runs_d.is_dir() else []
    return [_run_row(r["run"]) for r in records], [row for r in records for row in r["legs"]]


def race_record(out: Path) -> tuple[list[dict], dict]:
    """A race job's one run (the shape of a sweep's run row, so lists read alike) and its
    record: plan, trajectory, flight and the flown path."""
    race = json.loads((out / "race.json").read_text(encoding="utf-8"))
    return [race["run"]], race


def job_results(out: Path, kind: str, files: list[str]) -> dict:
    if kind == "race":
        if not (out / "race.json").is_file():
            return finite({"runs": [], "legs": [], "summary": [], "files": files, "race": None})
        runs, race = race_record(out)
        legs = race.get("legs", [])
        return finite(
            {"runs": runs, "legs": legs, "summary": summarize(runs), "files": files, "race": race}
        )
    runs, legs = sweep_records(out)
    return finite(
        {
            "runs": runs,
            "legs": legs,
            "summary": summarize(runs, legs),
            "conditions": conditions(out),
            "files": files,
        }
    )
