"""The sweep's report: a summary table per track and planner config (Markdown and HTML), with
the plots of `experiments.plots.sweep`, all rebuilt from the saved tables alone."""

from __future__ import annotations

import html
import json
import math
from pathlib import Path

import numpy as np
import pandas as pd

from experiments.bench.storage import load_results
from experiments.outputs import write_text


def _q(values: pd.Series) -> tuple[float, float, float]:
    v = pd.to_numeric(values, errors="coerce").dropna()
    if v.empty:
        return (math.nan, math.nan, math.nan)
    q1, med, q3 = np.percentile(v.to_numpy(float), [25, 50, 75])
    return (float(med), float(q1), float(q3))


def _fmt_q(q: tuple[float, float, float], digits: int = 3) -> str:
    med, q1, q3 = q
    if not math.isfinite(med):
        return "–"
    return f"{med:.{digits}g} [{q1:.{digits}g}, {q3:.{digits}g}]"


def summary_table(runs: pd.DataFrame) -> pd.DataFrame:
    """One row per track and planner config: success and the medians [IQR] that matter."""
    rows = []
    flown_any = bool(runs["flown"].fillna(False).astype(bool).any()) if len(runs) else False
    for (track, label), g in runs.groupby(["track", "label"], sort=False):
        n = len(g)
        solved = g["solved"].fillna(False).astype(bool)
        row = {
            "track": track,
            "planner": label,
            "name": g["planner"].iloc[0],
            "params": _params_text(g["params"].iloc[0]),
            "runs": n,
            "crashed": int((g["status"] != "ok").sum()),
            "solved %": 100.0 * solved.mean() if n else math.nan,
            "first solution s": _fmt_q(_q(g["first_solution_s"])),
            "planning time s": _fmt_q(_q(g["planning_time_s"])),
            "warm-up s": _fmt_q(_q(g["warmup_s"])) if "warmup_s" in g else "–",
            "iterations/s": _fmt_q(_q(_per_second(g))),
            "length m": _fmt_q(_q(g["length"][solved]), 4),
        }
        if flown_any:
            fs = g["flight_success"].astype("boolean").fillna(False).astype(bool)
            row["flight success %"] = 100.0 * fs.mean() if n else math.nan
            row["lap time s"] = _fmt_q(_q(g["lap_time_s"]))
            row["max tracking error m"] = _fmt_q(_q(g["max_tracking_error_m"]))
            row["min clearance m"] = _fmt_q(_q(g["min_clearance_m"]))
        rows.append(row)
    return pd.DataFrame(rows)


def _trivial(legs: pd.DataFrame) -> pd.Series:
    if "trivial" not in legs:
        return pd.Series(False, index=legs.index)
    return legs["trivial"].astype("boolean").fillna(False).astype(bool)


def trivial_legs(legs: pd.DataFrame, track: str) -> tuple[list[int], list[int]]:
    """(trivial leg indices, all leg indices) of a track: a leg is trivial when every run
    found its straight segment free (every planner then returns that segment)."""
    t = legs[legs["track"] == track]
    flags = _trivial(t).groupby(t["leg"].astype(int)).all()
    return sorted(int(i) for i, v in flags.items() if v), sorted(int(i) for i in flags.index)


def nontrivial_table(legs: pd.DataFrame) -> pd.DataFrame:
    """Per track and planner config, over the legs whose straight line is blocked only (the
    legs where planners can differ): legs solved %, and per run the summed time, first
    solution and length of those legs, medians [IQR]. Empty when no leg is trivial."""
    if legs.empty or not _trivial(legs).any():
        return pd.DataFrame()
    hard = legs[~_trivial(legs)]
    rows = []
    for (track, label), g in hard.groupby(["track", "label"], sort=False):
        solved = g["solved"].fillna(False).astype(bool)
        per_run = g.groupby("run_id")
        all_solved = per_run["solved"].all()
        length = per_run["length"].sum(min_count=1).where(all_solved)
        rows.append(
            {
                "track": track,
                "planner": label,
                "legs": int(g["leg"].nunique()),
                "legs solved %": 100.0 * solved.mean() if len(g) else math.nan,
                "first solution s": _fmt_q(_q(per_run["first_solution_s"].sum(min_count=1))),
                "planning time s": _fmt_q(_q(per_run["time_s"].sum(min_count=1))),
                "length m": _fmt_q(_q(length), 4),
            }
        )
    return pd.DataFrame(rows)


def uncertainty_table(runs: pd.DataFrame) -> pd.DataFrame:
    """Per track x planner config x policy: success with its 95 % Wilson interval, mean and
    median lap over successful runs, replans and the worst latency, the failure causes.
    Empty when the sweep has neither trials nor a policy other than inflate."""
    from experiments.trials import failure_cause, wilson

    if "uncertainty" not in runs or not (
        runs["trial"].notna().any() or (runs["uncertainty"] != "inflate").any()
    ):
        return pd.DataFrame()
    rows = []
    for (track, label, policy), g in runs.groupby(["track", "label", "uncertainty"], sort=False):
        ok = g["success"].astype("boolean").fillna(False).astype(bool)
        n, k = len(g), int(ok.sum())
        lo, hi = wilson(k, n)
        laps = pd.to_numeric(g["lap_time_s"][ok], errors="coerce").dropna()
        causes = (
            g["failure"][~ok]
            .fillna("")
            .map(lambda f: failure_cause(f.removeprefix("flight: ")) or "failed")
            .value_counts()
        )
        rows.append(
            {
                "track": track,
                "planner": label,
                "uncertainty": policy,
                "runs": n,
                "success %": 100.0 * k / n if n else math.nan,
                "95 % Wilson": f"{100 * lo:.1f}-{100 * hi:.1f} %",
                "mean lap s": float(laps.mean()) if len(laps) else math.nan,
                "median lap s": float(laps.median()) if len(laps) else math.nan,
                "replans": int(pd.to_numeric(g["replans"], errors="coerce").fillna(0).sum()),
                "max replan latency ms": 1e3
                * float(pd.to_numeric(g["max_replan_latency_s"], errors="coerce").max()),
                "failures": "; ".join(f"{c} x {v}" for v, c in causes.items()) or "none",
            }
        )
    return pd.DataFrame(rows)


def trajectory_table(runs: pd.DataFrame) -> pd.DataFrame:
    """Per track x planner config x trajectory method: flown success, mean lap, the racing
    line's point-mass bound and lap / bound, its solve time, fallbacks to the spline. Empty
    when every run flew the spline (the table has nothing to compare)."""
    if "trajectory" not in runs or not (runs["trajectory"].fillna("spline") != "spline").any():
        return pd.DataFrame()
    rows = []
    for (track, label, method), g in runs.groupby(["track", "label", "trajectory"], sort=False):
        ok = g["success"].astype("boolean").fillna(False).astype(bool)
        laps = pd.to_numeric(g["lap_time_s"][ok], errors="coerce").dropna()
        bound = pd.to_numeric(g["point_mass_lap_s"], errors="coerce")
        rows.append(
            {
                "track": track,
                "planner": label,
                "trajectory": method,
                "runs": len(g),
                "success %": 100.0 * int(ok.sum()) / len(g),
                "mean lap s": float(laps.mean()) if len(laps) else math.nan,
                "point-mass bound s": float(bound.mean()) if bound.notna().any() else math.nan,
                "lap / bound": float(
                    (pd.to_numeric(g["lap_time_s"], errors="coerce")[ok] / bound[ok]).mean()
                )
                if bound.notna().any()
                else math.nan,
                "solve CPU s": float(
                    pd.to_numeric(g["trajectory_solve_cpu_s"], errors="coerce").median()
                ),
                "fallbacks": int((g["trajectory_fallback"].fillna("") != "").sum()),
            }
        )
    return pd.DataFrame(rows)


def sim_table(runs: pd.DataFrame) -> pd.DataFrame:
    """Per track x planner config x simulator: flown success and mean race / lap time over
    successes, and beside the first simulator the difference on the same plans (runs that
    differ only in the simulator). Empty unless the sweep flew in more than one simulator."""
    if "sim" not in runs or runs["sim"].dropna().nunique() < 2:
        return pd.DataFrame()
    runs = runs.assign(
        plan_key=runs["run_id"].str.replace(r"__(pybullet|crazyflow)$", "", regex=True)
    )
    first = runs["sim"].dropna().iloc[0]
    rows = []
    for (track, label, sim), g in runs.groupby(["track", "label", "sim"], sort=False):
        ok = g["success"].astype("boolean").fillna(False).astype(bool)
        race = pd.to_numeric(g["race_time_s"], errors="coerce")[ok]
        laps = pd.to_numeric(g["lap_time_s"], errors="coerce")[ok]
        base = runs[(runs["track"] == track) & (runs["label"] == label) & (runs["sim"] == first)]
        b_ok = base["success"].astype("boolean").fillna(False).astype(bool)
        both = pd.merge(
            g[ok][["plan_key", "race_time_s"]],
            base[b_ok][["plan_key", "race_time_s"]],
            on="plan_key",
            suffixes=("", "_base"),
        )
        diff = pd.to_numeric(both["race_time_s"], errors="coerce") - pd.to_numeric(
            both["race_time_s_base"], errors="coerce"
        )
        rows.append(
            {
                "track": track,
                "planner": label,
                "sim": sim,
                "runs": len(g),
                "success %": 100.0 * int(ok.sum()) / len(g),
                f"success - {first} (pts)": 100.0 * (int(ok.sum()) / len(g) - b_ok.mean())
                if len(base)
                else math.nan,
                "mean race s": float(race.mean()) if race.notna().any() else math.nan,
                "mean lap s": float(laps.mean()) if laps.notna().any() else math.nan,
                f"race - {first} s (same plans)": float(diff.mean())
                if diff.notna().any()
                else math.nan,
            }
        )
    return pd.DataFrame(rows)


def _per_second(g: pd.DataFrame) -> pd.Series:
    """Each run's iterations over its planning time (all legs), where both are known."""
    t = pd.to_numeric(g["planning_time_s"], errors="coerce")
    it = pd.to_numeric(g["iterations"], errors="coerce")
    return (it / t.where(t > 0)).replace([np.inf, -np.inf], np.nan)


def _params_text(raw) -> str:
    params = json.loads(raw) if isinstance(raw, str) and raw else {}
    return ", ".join(f"{k}={v}" for k, v in sorted(params.items())) or "defaults"


def budget_text(runs: pd.DataFrame) -> str:
    if runs.empty:
        return ""
    r = runs.iloc[0]
    parts = []
    if pd.notna(r["iterations_budget"]):
        parts.append(f"{int(r['iterations_budget'])} iterations")
    if pd.notna(r["time_limit_budget"]):
        parts.append(f"{float(r['time_limit_budget']):g} s")
    seeds = sorted(set(int(s) for s in runs["seed"]))
    first = " (whichever ends first)" if len(parts) > 1 else ""
    return (
        f"Budget per leg: {' and '.join(parts)}{first}; seeds {seeds}; "
        f"flown: {'yes' if bool(r['fly']) else 'no'}."
    )


def failures_table(runs: pd.DataFrame) -> pd.DataFrame:
    bad = runs[(runs["status"] != "ok") | (runs["failure"].fillna("") != "")]
    return bad[["run_id", "status", "failure"]].reset_index(drop=True)


def markdown_table(df: pd.DataFrame) -> str:
    if df.empty:
        return "_none_\n"

    def cell(v) -> str:
        if isinstance(v, float):
            return "–" if not math.isfinite(v) else f"{v:.4g}"
        return str(v).replace("|", "\\|").replace("\n", " ")

    lines = [
        "| " + " | ".join(map(str, df.columns)) + " |",
        "|" + "|".join("---" for _ in df.columns) + "|",
    ]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in df.itertuples(index=False)]
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------- plots


# ---------------------------------------------------------------- report files


def build_report(out_dir: str | Path) -> Path:
    """DIR/report.md, DIR/report.html and DIR/plots/ from the saved tables."""
    from experiments.bench.conditions import conditions_text, read_conditions
    from experiments.bench.ompl_log import progress_left_out

    out = Path(out_dir)
    runs, legs, progress = load_results(out)
    summary = summary_table(runs)
    hard = nontrivial_table(legs)
    conditions = conditions_text(read_conditions(out))
    policies = uncertainty_table(runs) if len(runs) else pd.DataFrame()
    methods = trajectory_table(runs) if len(runs) else pd.DataFrame()
    sims = sim_table(runs) if len(runs) else pd.DataFrame()
    failures = failures_table(runs)
    from experiments.plots.sweep import make_plots

    plots = make_plots(runs, legs, progress, out / "plots") if len(runs) else {}
    title = f"Benchmark report: {out.resolve().name}"
    n_crash = int((runs["status"] != "ok").sum()) if len(runs) else 0
    intro = (
        f"{len(runs)} runs ({n_crash} crashed or timed out), "
        f"{runs['track'].nunique() if len(runs) else 0} tracks, "
        f"{runs['label'].nunique() if len(runs) else 0} planner configs. "
        "Medians with [25th, 75th percentile]; first solution = the time until a whole race "
        "path exists (sum over legs of each leg's time to its first path)."
    )
    db_note = (
        f"The OMPL benchmark database `ompl.db` (logs in `ompl/`) opens in Planner Arena: "
        f"`gateplan arena {out}` (needs `pip install 'gateplan[arena]'`)."
    )
    left = progress_left_out(out)
    if left:
        db_note += (
            f" Progress left out of the database for {len(left)} planner x leg groups too "
            "sparse for the Arena's loess (planners that stop at their first solution, "
            "trivial legs): " + ", ".join(f"{d['planner']} on {d['experiment']}" for d in left)
        )
    intro = f"{intro} {budget_text(runs)}"
    lead = []
    all_legs = [i for t in dict.fromkeys(legs["track"]) for i in trivial_legs(legs, t)[1]]
    n_trivial = sum(len(trivial_legs(legs, t)[0]) for t in dict.fromkeys(legs["track"]))
    if len(legs) and n_trivial == len(all_legs):
        lead.append(
            "**Every leg of this sweep is trivial**: its straight line is free, so every "
            "planner returns that segment at once and the comparison says nothing about the "
            "planners. Use a track whose legs are blocked (e.g. forest.toml, low-loop.toml)."
        )
    elif n_trivial:
        lead.append(
            f"{n_trivial} of {len(all_legs)} legs are trivial (straight line free: every "
            "planner ties there); each track's second table summarises the other legs only."
        )
    md = [f"# {title}", "", *lead, "", intro, "", conditions, "", db_note, ""]
    body = [
        f"<h1>{html.escape(title)}</h1>",
        *[f"<p><b>{html.escape(x.replace('**', ''))}</b></p>" for x in lead],
        f"<p>{html.escape(intro)}</p>",
        f"<p>{html.escape(conditions)}</p>",
        f"<p>{html.escape(db_note)}</p>",
    ]
    for track in dict.fromkeys(summary["track"]) if len(summary) else []:
        t = summary[summary["track"] == track].drop(columns=["track"])
        triv, every = trivial_legs(legs, track)
        note = (
            f"Trivial legs (straight line free): {triv} of {len(every)}."
            if triv
            else f"No trivial leg (all {len(every)} legs need a planner)."
        )
        if triv and len(triv) == len(every):
            note = f"Every leg of {track} is trivial: every planner ties on this track."
        md += [f"## {track}", "", note, "", "All legs:", "", markdown_table(t), ""]
        body += [
            f"<h2>{html.escape(track)}</h2>",
            f"<p>{html.escape(note)}</p>",
            t.to_html(index=False, na_rep="–", float_format=lambda v: f"{v:.4g}"),
        ]
        if len(hard) and (hard["track"] == track).any():
            h = hard[hard["track"] == track].drop(columns=["track"])
            md += ["Non-trivial legs only:", "", markdown_table(h), ""]
            body += [
                "<h3>Non-trivial legs only</h3>",
                h.to_html(index=False, na_rep="–", float_format=lambda v: f"{v:.4g}"),
            ]
        for frame, heading, caption in (
            (
                policies,
                "Under uncertainty",
                "success over the trials' true tracks; laps over successful runs",
            ),
            (
                methods,
                "Trajectory methods",
                "flown laps; the point-mass bound is the "
                "racing line's lower bound under the same limits",
            ),
            (
                sims,
                "Simulators",
                "the same plans flown in each simulator, judged by the same rules; race time "
                "from the first control step on the ground to the last gate",
            ),
        ):
            if len(frame):
                sub = frame[frame["track"] == track].drop(columns=["track"])
                md += [f"{heading} ({caption}):", "", markdown_table(sub), ""]
                body += [
                    f"<h3>{html.escape(heading)}</h3>",
                    sub.to_html(index=False, na_rep="–", float_format=lambda v: f"{v:.4g}"),
                ]
        for p in plots.get(track, []):
            rel = f"plots/{p.name}"
            md.append(f"![{p.stem}]({rel})")
            body.append(
                f'<a href="{html.escape(rel)}"><img src="{html.escape(rel)}" '
                f'alt="{html.escape(p.stem)}"></a>'
            )
        md.append("")
    md += ["## Failures and unsolved runs", "", markdown_table(failures)]
    body += [
        "<h2>Failures and unsolved runs</h2>",
        failures.to_html(index=False) if len(failures) else "<p>none</p>",
    ]
    write_text(out / "report.md", "\n".join(md) + "\n")
    page = html_page(title, "".join(body))
    write_text(out / "report.html", page)
    return out / "report.md"


# One image per row at up to the page's full width (a 4-panel figure is unreadable at half
# width); a click opens the image at its full size.
STYLE = (
    "body{font-family:sans-serif;max-width:1200px;margin:auto;padding:0 8px}"
    "table{border-collapse:collapse;font-size:13px}td,th{border:1px solid #ccc;"
    "padding:3px 6px}a>img{display:block;max-width:100%;height:auto;margin:8px 0}"
)


def html_page(title: str, body: str) -> str:
    return (
        f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}"
        f"</title><style>{STYLE}</style></head><body>{body}</body></html>\n"
    )
