"""The race folder's plots: the track with the planned path, the spline and the flown path.

The track itself is drawn by `experiments.plots.track`, the one place a track is drawn.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from experiments.outputs import save_figure  # noqa: E402
from experiments.plots.track import (  # noqa: E402
    draw_path_3d,
    draw_path_height_top,
    draw_path_top,
    draw_track_3d,
    draw_track_top,
    height_colorbar,
    height_norm,
)

STYLE = {
    "plan": {"color": "0.2", "linewidth": 0.8, "linestyle": "--", "label": "planned path"},
    "spline": {"color": "tab:green", "linewidth": 1.6, "label": "trajectory (spline)"},
    "flown": {"color": "tab:red", "linewidth": 1.2, "label": "flown"},
}


def _style(key: str, planner: str) -> dict:
    """The planned path in its planner's colour (`experiments.palette`), as in the report."""
    if key != "plan":
        return STYLE[key]
    from experiments.palette import planner_color

    return {**STYLE[key], "color": planner_color(planner), "label": f"planned path ({planner})"}


def method_label(result) -> str:
    """The legend of the trajectory that was flown: the method that ran (a time-optimal request
    that fell back to the spline says so)."""
    traj = result.trajectory
    info = traj.info or {}
    lines = sum(getattr(r, "method", "") == "time-optimal" for r in result.replans)
    after = f"; {lines} of {len(result.replans)} replans the racing line" if lines else ""
    if traj.method == "time-optimal":
        return f"trajectory (racing line, {info.get('solver', 'compiled point mass')}{after})"
    if info.get("requested") == "time-optimal":
        return f"trajectory (spline: the racing line fell back{after})"
    return "trajectory (spline)"


def _paths(plan, result) -> dict[str, np.ndarray]:
    traj = result.trajectory
    t = np.linspace(0.0, traj.duration, max(200, int(traj.duration * 100)))
    states = result.states
    return {
        "plan": np.asarray(plan.waypoints, dtype=float),
        "spline": traj.states(t)[0],
        "flown": states[["x", "y", "z"]].to_numpy(),
    }


def plot_race(plan, result, out_dir: str | Path) -> list[str]:
    """Write top.png, 3d.png and speed_error.png into `out_dir`; returns the paths."""
    out = Path(out_dir)
    track = plan.track
    paths = _paths(plan, result)
    written = []

    fig, ax = plt.subplots(figsize=(8, 7))
    norm = height_norm(track)
    draw_track_top(ax, track, inflated=True, heights=norm)
    for key, pts in paths.items():
        if key == "spline":  # what was flown to, on top, coloured by its height
            lc = draw_path_height_top(
                ax,
                pts,
                norm,
                linewidths=2.6,
                zorder=4,
                label=f"{method_label(result)}, colour: height",
            )
            height_colorbar(fig, ax, lc)
        else:
            draw_path_top(ax, pts, **{**_style(key, plan.planner), "zorder": 3})
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"{track.name}: {plan.planner}, top view")
    ax.legend(loc="best", fontsize=8)
    written.append(_save(fig, out / "top.png"))

    fig = plt.figure(figsize=(8, 7))
    ax = fig.add_subplot(projection="3d")
    draw_track_3d(ax, track)
    for key, pts in paths.items():
        style = _style(key, plan.planner)
        if key == "spline":
            style = {**style, "label": method_label(result)}
        draw_path_3d(ax, pts, **style)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.set_title(f"{track.name}: {plan.planner}, 3D")
    ax.legend(loc="upper left", fontsize=8)
    written.append(_save(fig, out / "3d.png"))

    written.append(_save(_speed_error_figure(result), out / "speed_error.png"))
    return written


def _speed_error_figure(result):
    s = result.states
    t0 = float(s.loc[s.phase == "track", "t"].min()) if (s.phase == "track").any() else 0.0
    t = s.t.to_numpy() - t0
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    a1.plot(t, np.hypot(np.hypot(s.vx, s.vy), s.vz), color="tab:red", lw=1.0, label="flown")
    a1.plot(
        t,
        np.hypot(np.hypot(s.ref_vx, s.ref_vy), s.ref_vz),
        color="tab:green",
        lw=1.0,
        label="setpoint",
    )
    a1.axhline(result.trajectory.v_max, color="gray", ls=":", lw=0.8, label="v_max")
    a1.set_ylabel("speed (m/s)")
    a1.legend(loc="upper right", fontsize=8)
    a2.plot(t, s.error, color="tab:purple", lw=1.0)
    a2.set_ylabel("tracking error (m)")
    a2.set_xlabel("time since the start of the trajectory (s)")
    for ax in (a1, a2):
        for gid, tg in zip(result.gates_passed, result.gate_times_s, strict=False):
            ax.axvline(tg, color="tab:orange", lw=0.6, alpha=0.7)
            if ax is a1:
                ax.annotate(
                    f"gate {gid}",
                    (tg, 0),
                    xytext=(2, 2),
                    textcoords="offset points",
                    fontsize=7,
                    color="tab:orange",
                )
        for name in ("track",):
            ph = s[s.phase == name]
            if len(ph):
                ax.axvspan(ph.t.min() - t0, ph.t.max() - t0, color="tab:green", alpha=0.05)
    fig.suptitle("speed and tracking error (shaded: trajectory tracking)")
    return fig


def plot_speed_by_method(trajectories: dict, path: str | Path, title: str = "") -> str:
    """speed along the line for each trajectory method ({"spline": traj, "time-optimal": traj}),
    against the distance travelled, with each gate crossing marked; writes `path`."""
    fig, ax = plt.subplots(figsize=(9, 4))
    for k, (label, traj) in enumerate(trajectories.items()):
        t = np.linspace(0.0, traj.duration, max(400, int(traj.duration * 400)))
        pos, vel, _ = traj.states(t)
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pos, axis=0), axis=1))])
        color = f"C{k}"
        ax.plot(
            s,
            np.linalg.norm(vel, axis=1),
            color=color,
            lw=1.3,
            label=f"{label}: lap {traj.lap_duration:.2f} s",
        )
        for tg in traj.gate_times:
            ax.axvline(float(np.interp(tg, t, s)), color=color, lw=0.6, ls=":", alpha=0.8)
    v_max = max(traj.v_max for traj in trajectories.values())
    ax.axhline(v_max, color="gray", ls="--", lw=0.8, label="v_max")
    ax.set_xlabel("distance travelled (m); dotted: gate crossings")
    ax.set_ylabel("speed (m/s)")
    ax.set_title(title or "speed along the line")
    ax.legend(loc="lower right", fontsize=8)
    return _save(fig, Path(path))


def _save(fig, path: Path) -> str:
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return str(path)
