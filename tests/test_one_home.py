"""One home per fact (issue 18, item 3): the sweep's record types, the finite-number rule, the
`dims` default and atomic JSON writing each live in one place, and the rest of the tree reads
them from there. The scans are over the source (`ast`), so a second copy fails here."""

from __future__ import annotations

import ast
import dataclasses
import math
from pathlib import Path

import numpy as np

from collision.track import DEFAULT_DIMS
from experiments.bench.records import (
    INT_COLUMNS,
    LEG_COLUMNS,
    PROGRESS_COLUMNS,
    RUN_COLUMNS,
    RunRow,
    as_row,
)
from experiments.bench.spec import RunSpec
from experiments.bench.storage import frame
from experiments.bench.worker import execute_run, failure_record
from experiments.settings import PlanSettings, RaceSettings
from experiments.tracks import default_track_path
from planners.finite import finite

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("collision", "planners", "experiments")


def sources():
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            yield path.relative_to(ROOT).as_posix(), ast.parse(path.read_text(encoding="utf-8"))


def spec(**kw) -> RunSpec:
    path = default_track_path()
    base = dict(
        run_id="r0",
        index=0,
        track_path=str(path),
        track_name="forest",
        track_text=Path(path).read_text(encoding="utf-8"),
        label="biased-rrtstar",
        race=RaceSettings(plan=PlanSettings(planner="biased-rrtstar", seed=1, iterations=60)),
    )
    return RunSpec(**{**base, **kw})


# ---------------------------------------------------------------- run records


def test_a_failure_record_is_every_column_with_the_not_run_values():
    row = failure_record(spec(), "timeout: killed", elapsed_s=2.5)["run"]
    assert list(row) == RUN_COLUMNS
    assert row["status"] == "failed" and row["failure"] == "timeout: killed"
    assert row["elapsed_s"] == 2.5 and row["legs"] == 0 and row["flight_success"] is None
    assert math.isnan(row["race_time_s"]) and row["trajectory"] == "spline"


def test_a_finished_run_fills_the_same_columns_as_a_failed_one():
    record = execute_run(spec())
    assert list(record["run"]) == RUN_COLUMNS
    assert record["run"]["status"] == "ok" and record["run"]["legs"] > 0
    assert record["legs"] and all(list(leg) == LEG_COLUMNS for leg in record["legs"])
    assert all(list(p) == PROGRESS_COLUMNS for p in record["progress"])
    assert {"from", "to"} <= set(LEG_COLUMNS) and "from_" not in LEG_COLUMNS


def test_integer_columns_come_from_the_field_types():
    assert {"index", "seed", "legs", "nodes", "collisions", "leg"} <= set(INT_COLUMNS)
    assert not {"length", "replans", "trial", "status"} & set(INT_COLUMNS)
    df = frame([failure_record(spec(), "x")["run"]], RUN_COLUMNS)
    assert df["seed"].dtype == "Int64" and df["legs"].dtype == "Int64"
    assert df["flight_success"].dtype == "boolean"


def test_run_row_defaults_are_the_failure_values():
    required = [f.name for f in dataclasses.fields(RunRow) if f.default is dataclasses.MISSING]
    row = as_row(RunRow(**dict.fromkeys(required, 0)))
    assert row["status"] == "failed" and row["success"] is False and row["gates_passed"] == "[]"


# ---------------------------------------------------------------- the finite-number rule


def test_finite_makes_nan_and_infinity_null_everywhere():
    value = {"a": [math.nan, np.float32("inf"), np.float64(1.5), 2, True, "x"], "b": (-math.inf,)}
    assert finite(value) == {"a": [None, None, 1.5, 2, True, "x"], "b": [None]}
    assert finite(None) is None and finite(np.int64(7)) == 7


def test_there_is_one_finite_helper():
    """Not one per output format: plan and flight dicts, the service, OMPL's log read this one."""
    helpers = []
    for name, tree in sources():
        for node in ast.walk(tree):
            if isinstance(node, ast.FunctionDef) and "finite" in node.name:
                helpers.append(f"{name} {node.name}")
    assert helpers == ["planners/finite.py finite"], helpers


def test_the_flight_dict_rounds_through_the_finite_helper():
    from experiments.flight.fly import _rounded

    assert _rounded(math.nan) is None and _rounded(None) is None
    assert _rounded(np.float32(1.23456789)) == 1.234568 and _rounded(3) == 3.0


# ---------------------------------------------------------------- the dims default


def test_the_dims_default_is_written_once():
    """A `dims` parameter or field defaulting to a literal (not `DEFAULT_DIMS`) is a copy."""
    copies = []
    for name, tree in sources():
        for node in ast.walk(tree):
            pairs = []
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                args = node.args.args + node.args.kwonlyargs
                defaults = [None] * (len(node.args.args) - len(node.args.defaults))
                defaults += node.args.defaults + node.args.kw_defaults
                pairs = [(a.arg, d) for a, d in zip(args, defaults, strict=True)]
            elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
                pairs = [(node.target.id, node.value)]
            for arg, default in pairs:
                if arg == "dims" and default is not None:
                    text = ast.unparse(default)
                    if "DEFAULT_DIMS" not in text:
                        copies.append(f"{name}:{node.lineno} dims = {text}")
    assert copies == [], copies
    from experiments.settings import SweepSettings
    from planners.settings import PlanSettings

    assert PlanSettings().dims == DEFAULT_DIMS == SweepSettings.model_fields["dims"].default


# ---------------------------------------------------------------- atomic JSON


def test_every_json_file_is_written_through_outputs():
    """`json.dump` to a file, or `.write_text(json.dumps(...))`, bypasses the temp-file-and-
    rename of `experiments.outputs.write_json` (a reader could see half a file)."""
    raw = []
    for name, tree in sources():
        if name == "experiments/outputs.py":
            continue
        for node in ast.walk(tree):
            if not isinstance(node, ast.Call):
                continue
            call = ast.unparse(node.func)
            if call == "json.dump" or (
                call.endswith(".write_text") and "json.dumps" in ast.unparse(node)
            ):
                raw.append(f"{name}:{node.lineno} {call}")
    assert raw == [], raw


# ---------------------------------------------------------------- leftovers


def test_no_code_is_rebuilt_from_git_history():
    """The speed scripts' baselines are measured in the same process (FclWorld, OMPL), never
    an old commit extracted from git at run time (a shallow clone has none)."""
    calls = [
        f"{name}:{node.lineno}"
        for name, tree in sources()
        for node in ast.walk(tree)
        if isinstance(node, ast.Constant) and node.value == "git"
    ]
    assert calls == [], calls


def test_no_budget_check_is_recomputed():
    """`Budget.unbudgeted` says "no budget: the convergence rule"; nobody spells it again.
    (planners/biased_rrtstar.py still does: it is being rewritten on another branch.)"""
    copies = []
    for name, tree in sources():
        if name in ("planners/problem.py", "planners/biased_rrtstar.py"):
            continue
        for node in ast.walk(tree):
            text = ast.unparse(node) if isinstance(node, ast.BoolOp) else ""
            if "iterations is None" in text and "time_limit is None" in text:
                copies.append(f"{name}:{node.lineno} {text}")
    assert copies == [], copies
