"""The race folder's plots: the track with the planned path, the spline and the flown path.

Track drawing comes from `experiments.plot_track` when it exists (the one place a track is
drawn); until then a minimal drawing of the same parts is used here.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from collision.parts import BoxPart, track_parts  # noqa: E402
from collision.track import Track  # noqa: E402

try:  # the shared track drawing, when the planners side has shipped it
    from experiments import plot_track as _shared
except ImportError:  # pragma: no cover - depends on the tree
    _shared = None

STYLE = {
    "plan": {"color": "tab:blue", "lw": 1.0, "ls": "--", "label": "planned path"},
    "spline": {"color": "tab:green", "lw": 1.6, "label": "trajectory (spline)"},
    "flown": {"color": "tab:red", "lw": 1.2, "label": "flown"},
}


def _box_corners(part: BoxPart) -> np.ndarray:
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    return part.center + (signs * part.half) @ part.axes


def _draw_track_top(ax, track: Track) -> None:
    from matplotlib.patches import Circle, Polygon

    for inflated, alpha in ((True, 0.15), (False, 0.8)):
        for part in track_parts(track, inflated=inflated):
            colour = "tab:orange" if part.name.startswith("gate") else "dimgray"
            if isinstance(part, BoxPart):
                c = _box_corners(part)[:, :2]
                hull = c[[0, 2, 6, 4]]
                ax.add_patch(Polygon(hull, closed=True, color=colour, alpha=alpha, lw=0))
            else:
                ax.add_patch(Circle(part.xy, part.radius, color=colour, alpha=alpha, lw=0))
    for g in track.gates:
        ax.annotate(str(g.id), g.center[:2], xytext=(6, 6), textcoords="offset points",
                    fontsize=9, color="tab:orange")
    lo, hi = track.arena.low, track.arena.high
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")


def _draw_track_3d(ax, track: Track) -> None:
    edges = [(0, 1), (0, 2), (0, 4), (1, 3), (1, 5), (2, 3), (2, 6), (3, 7), (4, 5), (4, 6),
             (5, 7), (6, 7)]
    theta = np.linspace(0, 2 * np.pi, 25)
    for part in track_parts(track, inflated=False):
        colour = "tab:orange" if part.name.startswith("gate") else "dimgray"
        if isinstance(part, BoxPart):
            c = _box_corners(part)
            for a, b in edges:
                ax.plot(*zip(c[a], c[b], strict=True), color=colour, lw=0.8)
        else:
            x = part.xy[0] + part.radius * np.cos(theta)
            y = part.xy[1] + part.radius * np.sin(theta)
            for z in (part.z_low, part.z_high):
                ax.plot(x, y, np.full_like(x, z), color=colour, lw=0.6)
            for k in range(0, 24, 6):
                ax.plot([x[k]] * 2, [y[k]] * 2, [part.z_low, part.z_high], color=colour, lw=0.6)
    lo, hi = track.arena.low, track.arena.high
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])


def _path_top(ax, pts: np.ndarray, **kw) -> None:
    if _shared is not None and hasattr(_shared, "draw_path_top"):
        _shared.draw_path_top(ax, pts, **kw)
    else:
        ax.plot(pts[:, 0], pts[:, 1], **kw)


def _path_3d(ax, pts: np.ndarray, **kw) -> None:
    if _shared is not None and hasattr(_shared, "draw_path_3d"):
        _shared.draw_path_3d(ax, pts, **kw)
    else:
        ax.plot(pts[:, 0], pts[:, 1], pts[:, 2], **kw)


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

    fig, ax = plt.subplots(figsize=(7, 7))
    if _shared is not None and hasattr(_shared, "draw_track_top"):
        _shared.draw_track_top(ax, track, inflated=True)
    else:
        _draw_track_top(ax, track)
    for key, pts in paths.items():
        _path_top(ax, pts[:, :3], **STYLE[key])
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"{track.name}: {plan.planner}, top view")
    ax.legend(loc="best", fontsize=8)
    written.append(_save(fig, out / "top.png"))

    fig = plt.figure(figsize=(8, 7))
    ax = fig.add_subplot(projection="3d")
    if _shared is not None and hasattr(_shared, "draw_track_3d"):
        _shared.draw_track_3d(ax, track)
    else:
        _draw_track_3d(ax, track)
    for key, pts in paths.items():
        _path_3d(ax, pts, **STYLE[key])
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
    a1.plot(t, np.hypot(np.hypot(s.ref_vx, s.ref_vy), s.ref_vz), color="tab:green", lw=1.0,
            label="setpoint")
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
                ax.annotate(f"gate {gid}", (tg, 0), xytext=(2, 2), textcoords="offset points",
                            fontsize=7, color="tab:orange")
        for name in ("track",):
            ph = s[s.phase == name]
            if len(ph):
                ax.axvspan(ph.t.min() - t0, ph.t.max() - t0, color="tab:green", alpha=0.05)
    fig.suptitle("speed and tracking error (shaded: trajectory tracking)")
    return fig


def _save(fig, path: Path) -> str:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return str(path)
