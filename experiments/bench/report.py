"""The sweep's report: a summary table per track and planner config (Markdown and HTML) and
the Planner Arena style plots, all rebuilt from the saved tables alone."""

from __future__ import annotations

import html
import json
import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pandas as pd

from experiments.bench.storage import load_results
from experiments.names import slug
from experiments.outputs import save_figure, write_text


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


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


_LABEL_NAMES: dict[str, str] = {}  # planner config label -> planner name, of the report in hand


def config_colors(labels: list[str], names: Mapping[str, str]) -> dict[str, str]:
    """Each config's colour from its planner's name (`experiments.palette`), as on the service's
    page and in a run's plots. A planner run under several configs gives its colour to the
    first; the others take their label's colour, or the next palette colour not yet used."""
    from experiments.palette import PALETTE, planner_color

    out: dict[str, str] = {}
    for lab in labels:
        name = names.get(lab, lab)
        if name not in [names.get(x, x) for x in out]:
            out[lab] = planner_color(name)
    for lab in labels:
        if lab in out:
            continue
        used = set(out.values())
        c = planner_color(lab)
        out[lab] = c if c not in used else next((p for p in PALETTE if p not in used), c)
    return {lab: out[lab] for lab in labels}


def _colors(labels: list[str]) -> dict[str, str]:
    return config_colors(labels, _LABEL_NAMES)


def _box(ax, runs: pd.DataFrame, labels: list[str], column: str, ylabel: str) -> None:
    data = [
        pd.to_numeric(runs.loc[runs["label"] == lab, column], errors="coerce").dropna()
        for lab in labels
    ]
    box = ax.boxplot(
        [d.to_numpy() if len(d) else [np.nan] for d in data], showfliers=True, patch_artist=True
    )
    colors = _colors(labels)
    for patch, lab in zip(box["boxes"], labels, strict=True):
        patch.set_facecolor(colors[lab])
        patch.set_alpha(0.45)
    ax.set_xticks(range(1, len(labels) + 1), labels, rotation=30, ha="right")
    for i, (lab, d) in enumerate(zip(labels, data, strict=True), start=1):
        missing = int((runs["label"] == lab).sum()) - len(d)  # Planner Arena's habit
        if missing:
            ax.annotate(
                f"{missing} missing",
                (i, 1.0),
                xycoords=("data", "axes fraction"),
                ha="center",
                va="bottom",
                fontsize=7,
            )
    ax.set_ylabel(ylabel)
    ax.grid(axis="y", alpha=0.3)


def _bar(ax, runs: pd.DataFrame, labels: list[str], column: str, ylabel: str) -> None:
    pct = [
        100.0
        * runs.loc[runs["label"] == lab, column].astype("boolean").fillna(False).astype(bool).mean()
        for lab in labels
    ]
    colors = _colors(labels)
    ax.bar(range(len(labels)), pct, color=[colors[lab] for lab in labels])
    ax.set_xticks(range(len(labels)), labels, rotation=30, ha="right")
    ax.set_ylim(0, 109)
    ax.set_ylabel(ylabel)
    for i, v in enumerate(pct):
        ax.text(i, v + 1, f"{v:.0f}%", ha="center", fontsize=8)


def panels(
    runs: pd.DataFrame,
    labels: list[str],
    spec: list[tuple[str, str, str, str]],
    title: str,
    path: Path,
) -> Path:
    """One figure, one panel per (kind 'box'|'bar', column, y label, panel title)."""
    plt = _plt()
    fig, axes = plt.subplots(
        1, len(spec), figsize=(len(spec) * (1.4 + 0.75 * len(labels)), 4), squeeze=False
    )
    for ax, (kind, column, ylabel, sub) in zip(axes[0], spec, strict=True):
        (_box if kind == "box" else _bar)(ax, runs, labels, column, ylabel)
        ax.set_title(sub, fontsize=10)
    fig.suptitle(title)
    fig.tight_layout()
    save_figure(fig, path, dpi=90)
    plt.close(fig)
    return path


def summary_plot(runs: pd.DataFrame, track: str, path: Path) -> Path:
    """Box plots of time and length per planner config, and solved %."""
    t = runs[runs["track"] == track].copy()
    t.loc[~t["solved"].fillna(False).astype(bool), "length"] = np.nan
    labels = list(dict.fromkeys(t["label"]))
    return panels(
        t,
        labels,
        [
            ("box", "first_solution_s", "s", "time to first solution"),
            ("box", "planning_time_s", "s", "total planning time"),
            ("box", "length", "m", "race path length (solved)"),
            ("bar", "solved", "%", "solved"),
        ],
        track,
        path,
    )


def median_band(curves: list[np.ndarray], z: float = 1.96) -> tuple[np.ndarray, ...]:
    """Median over runs at each grid time and a ~95% confidence interval of that median from
    order statistics (no distribution assumed); +inf (no path yet) counts as the worst cost."""
    a = np.sort(np.vstack(curves), axis=0)
    n = a.shape[0]
    lo = int(max(0, math.floor(n / 2 - z * math.sqrt(n) / 2)))
    hi = int(min(n - 1, math.ceil(n / 2 + z * math.sqrt(n) / 2)))
    med = np.median(a, axis=0)
    return med, a[lo], a[hi]


def cost_curves(progress: pd.DataFrame, legs: pd.DataFrame, track: str, path: Path) -> Path | None:
    """Best cost over time per leg (small multiples): median and its confidence band."""
    prog = progress[progress["track"] == track]
    if prog.empty:
        return None
    plt = _plt()
    leg_ids = sorted(set(legs.loc[legs["track"] == track, "leg"].astype(int)))
    labels = list(dict.fromkeys(legs.loc[legs["track"] == track, "label"]))
    colors = _colors(labels)
    ncol = min(3, len(leg_ids))
    nrow = math.ceil(len(leg_ids) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 3.2 * nrow), squeeze=False)
    tl = legs[legs["track"] == track]
    for ax, leg in zip(axes.flat, leg_ids, strict=False):
        lp = prog[prog["leg"] == leg]
        tmax = float(tl.loc[tl["leg"] == leg, "time_s"].max())
        if not math.isfinite(tmax) or tmax <= 0:
            tmax = float(lp["time_s"].max()) if len(lp) else 1.0
        grid = np.linspace(0.0, tmax, 200)
        for lab in labels:
            runs_of = tl[(tl["leg"] == leg) & (tl["label"] == lab)]["run_id"]
            curves = []
            for rid in runs_of:
                s = lp[lp["run_id"] == rid].sort_values("time_s")
                c = np.full(grid.shape, np.inf)
                if len(s):
                    idx = np.searchsorted(s["time_s"].to_numpy(), grid, side="right") - 1
                    vals = s["best_cost"].to_numpy(float)
                    vals = np.where(np.isfinite(vals), vals, np.inf)
                    vals = np.minimum.accumulate(vals)
                    c = np.where(idx >= 0, vals[np.clip(idx, 0, None)], np.inf)
                curves.append(c)
            if not curves:
                continue
            med, lo, hi = median_band(curves)
            finite = np.isfinite(med)
            ax.plot(grid[finite], med[finite], color=colors[lab], label=lab)
            band = np.isfinite(hi) & np.isfinite(lo)
            ax.fill_between(
                grid[band], lo[band], hi[band], color=colors[lab], alpha=0.2, linewidth=0
            )
        row = tl[tl["leg"] == leg].iloc[0]
        ax.set_title(f"leg {leg}: {row['from']} -> {row['to']}", fontsize=9)
        ax.set_xlabel("time s")
        ax.set_ylabel("best cost (length m)")
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(leg_ids) :]:
        ax.set_visible(False)
    axes.flat[0].legend(fontsize=7)
    fig.suptitle(f"{track}: best cost over time (median, 95% CI of the median)")
    fig.tight_layout()
    save_figure(fig, path, dpi=90)
    plt.close(fig)
    return path


def paths_plot(runs: pd.DataFrame, track_name: str, path: Path) -> Path | None:
    """Every planner config's race paths (all seeds) over the track, top view."""
    from experiments.plots.track import draw_track_top
    from experiments.tracks import load_track
    from planners.errors import InputError

    sel = runs[(runs["track"] == track_name) & runs["solved"].fillna(False).astype(bool)]
    if sel.empty:
        return None
    plt = _plt()
    try:  # the track file may have moved since the sweep: draw the paths without it
        track = load_track(sel["track_path"].iloc[0])
    except InputError:
        track = None
    labels = list(dict.fromkeys(runs.loc[runs["track"] == track_name, "label"]))
    colors = _colors(labels)
    fig, ax = plt.subplots(figsize=(6.5, 6.5))
    if track is not None:
        draw_track_top(ax, track, inflated=True)
    for lab in labels:
        first = True
        for wp in sel.loc[sel["label"] == lab, "waypoints"]:
            pts = np.asarray(json.loads(wp), dtype=float).reshape(-1, 3)
            if len(pts) < 2:
                continue
            ax.plot(
                pts[:, 0],
                pts[:, 1],
                color=colors[lab],
                lw=1.0,
                alpha=0.7,
                label=lab if first else None,
            )
            first = False
    ax.legend(fontsize=8, loc="best")
    ax.set_xlabel("x m")
    ax.set_ylabel("y m")
    ax.set_title(f"{track_name}: race paths, every seed")
    fig.tight_layout()
    save_figure(fig, path, dpi=90)
    plt.close(fig)
    return path


def trials_plot(runs: pd.DataFrame, track_name: str, path: Path) -> Path | None:
    """Every flown path of a sweep with trials over the nominal track, one panel per policy,
    with each trial's true gates drawn (redrawn from the run's seed and trial)."""
    from experiments.plots.track import draw_track_top
    from experiments.tracks import load_track
    from experiments.trials import true_track
    from planners.errors import InputError

    if "flown_path" not in runs:
        return None
    flown = runs["flown_path"].map(lambda v: isinstance(v, str) and v.startswith("["))
    sel = runs[(runs["track"] == track_name) & runs["trial"].notna() & flown.astype(bool)]
    if sel.empty:
        return None
    try:
        track = load_track(sel["track_path"].iloc[0])
    except InputError:
        return None
    policies = list(dict.fromkeys(sel["uncertainty"]))
    plt = _plt()
    fig, axes = plt.subplots(1, len(policies), figsize=(6 * len(policies), 6), squeeze=False)
    for ax, policy in zip(axes[0], policies, strict=True):
        draw_track_top(ax, track, inflated=False)
        g = sel[sel["uncertainty"] == policy]
        drawn = set()
        for _, r in g.iterrows():
            key = (int(r["seed"]), int(r["trial"]))
            if key not in drawn:  # the true gates of this trial: a thin bar each
                drawn.add(key)
                for gate in true_track(track, *key).gates:
                    c, u = np.asarray(gate.center), gate.u * gate.kind.opening / 2
                    ax.plot(
                        [c[0] - u[0], c[0] + u[0]],
                        [c[1] - u[1], c[1] + u[1]],
                        color="tab:orange",
                        lw=0.6,
                        alpha=0.5,
                    )
            pts = np.asarray(json.loads(r["flown_path"]), dtype=float).reshape(-1, 2)
            ok = bool(r["success"])
            ax.plot(pts[:, 0], pts[:, 1], lw=0.7, alpha=0.6, color="tab:green" if ok else "tab:red")
        k = int(g["success"].astype("boolean").fillna(False).sum())
        ax.set_title(f"{track_name}, {policy}: {k}/{len(g)} successful (green)")
        ax.set_xlabel("x m")
        ax.set_ylabel("y m")
        ax.set_aspect("equal")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def flight_plot(runs: pd.DataFrame, track: str, path: Path) -> Path | None:
    """Flight success, lap time, tracking error and clearance per planner config."""
    t = runs[(runs["track"] == track) & runs["flown"].fillna(False).astype(bool)]
    if t.empty:
        return None
    labels = list(dict.fromkeys(runs.loc[runs["track"] == track, "label"]))
    return panels(
        t,
        labels,
        [
            ("bar", "flight_success", "%", "flight success"),
            ("box", "lap_time_s", "s", "lap time"),
            ("box", "max_tracking_error_m", "m", "max tracking error"),
            ("box", "min_clearance_m", "m", "min clearance"),
        ],
        f"{track}: flights",
        path,
    )


def make_plots(
    runs: pd.DataFrame, legs: pd.DataFrame, progress: pd.DataFrame, folder: Path
) -> dict[str, list[Path]]:
    folder.mkdir(parents=True, exist_ok=True)
    for old in folder.glob("*.png"):
        old.unlink()
    out: dict[str, list[Path]] = {}
    for track in dict.fromkeys(runs["track"]):
        s = slug(track)
        plots = [
            summary_plot(runs, track, folder / f"summary_{s}.png"),
            cost_curves(progress, legs, track, folder / f"cost_{s}.png"),
            paths_plot(runs, track, folder / f"paths_{s}.png"),
            flight_plot(runs, track, folder / f"flight_{s}.png"),
            trials_plot(runs, track, folder / f"trials_{s}.png"),
        ]
        out[track] = [p for p in plots if p is not None]
    return out


# ---------------------------------------------------------------- report files


def build_report(out_dir: str | Path) -> Path:
    """DIR/report.md, DIR/report.html and DIR/plots/ from the saved tables."""
    from experiments.bench.conditions import conditions_text, read_conditions
    from experiments.bench.ompl_log import progress_left_out

    out = Path(out_dir)
    runs, legs, progress = load_results(out)
    _LABEL_NAMES.clear()
    _LABEL_NAMES.update(dict(zip(runs["label"], runs["planner"], strict=True)))
    summary = summary_table(runs)
    hard = nontrivial_table(legs)
    conditions = conditions_text(read_conditions(out))
    policies = uncertainty_table(runs) if len(runs) else pd.DataFrame()
    methods = trajectory_table(runs) if len(runs) else pd.DataFrame()
    sims = sim_table(runs) if len(runs) else pd.DataFrame()
    failures = failures_table(runs)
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
