"""The sweep's plots, Planner Arena style, drawn from the saved tables alone.

Per track: time and length box plots with solved % (`summary_plot`), best cost over time per
leg (`cost_curves`), the race paths over the track (`paths_plot`), flights and trial sets
(`flight_plot`, `trials_plot`). Each planner keeps its colour from `experiments.palette`.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pandas as pd

from experiments.names import slug
from experiments.outputs import save_figure


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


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


def _colors(frame: pd.DataFrame, labels: list[str]) -> dict[str, str]:
    """Colours of a table's configs (runs and legs both carry `label` and `planner`)."""
    return config_colors(labels, dict(zip(frame["label"], frame["planner"], strict=True)))


def _box(ax, runs: pd.DataFrame, labels: list[str], column: str, ylabel: str) -> None:
    data = [
        pd.to_numeric(runs.loc[runs["label"] == lab, column], errors="coerce").dropna()
        for lab in labels
    ]
    box = ax.boxplot(
        [d.to_numpy() if len(d) else [np.nan] for d in data], showfliers=True, patch_artist=True
    )
    colors = _colors(runs, labels)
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
    colors = _colors(runs, labels)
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
    colors = _colors(legs, labels)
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
    colors = _colors(runs, labels)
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
