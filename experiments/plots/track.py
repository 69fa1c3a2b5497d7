"""Reusable matplotlib drawing of tracks, paths and trees (Agg backend, no display needed).

Shapes come from `collision.parts.track_parts` (real and inflated), the single source of part
geometry, so a plot shows exactly what the checkers test.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Circle, Polygon  # noqa: E402

from collision.parts import BoxPart, CylinderPart, track_parts  # noqa: E402
from collision.track import Track  # noqa: E402
from experiments.outputs import save_figure  # noqa: E402

REAL = {"facecolor": "0.35", "edgecolor": "0.1", "alpha": 0.9, "linewidth": 0.6}
# Height cue of the top views: paths coloured by z, real parts filled by the height of their
# top, on one scale (the arena's floor to ceiling) with a colour bar. A path drawn in a colour
# above a pole's passes over it; the same colour as its top or below, through it.
HEIGHT_CMAP = "viridis"
INFLATED = {"facecolor": "tab:red", "edgecolor": "tab:red", "alpha": 0.15, "linewidth": 0.6}


def _box_corners(part: BoxPart) -> np.ndarray:
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    return part.center + (signs * part.half) @ part.axes


def _box_footprint(part: BoxPart) -> np.ndarray:
    """The box's outline seen from above (convex hull of its corners in x, y)."""
    from scipy.spatial import ConvexHull

    xy = _box_corners(part)[:, :2]
    try:
        return xy[ConvexHull(xy).vertices]
    except Exception:  # degenerate (flat) footprint
        return xy[[0, 2, 6, 4]]


def height_norm(track: Track):
    """The colour scale of heights: the arena's floor to its ceiling."""
    from matplotlib.colors import Normalize

    return Normalize(vmin=float(track.arena.low[2]), vmax=float(track.arena.high[2]))


def part_top(part) -> float:
    if isinstance(part, CylinderPart):
        return float(part.z_high)
    return float(_box_corners(part)[:, 2].max())


def draw_track_top(ax, track: Track, inflated: bool = True, heights=None) -> None:
    """Top view: arena, real parts (grey, or coloured by the height of their top on the
    `heights` scale), inflated parts (red, translucent), gate normals."""
    lo, hi = track.arena.low, track.arena.high
    ax.add_patch(
        Polygon(
            [(lo[0], lo[1]), (hi[0], lo[1]), (hi[0], hi[1]), (lo[0], hi[1])],
            closed=True,
            fill=False,
            edgecolor="0.5",
            linestyle="--",
        )
    )
    layers = [(track_parts(track, inflated=False), REAL)]
    if inflated:
        layers.insert(0, (track_parts(track, inflated=True), INFLATED))
    cmap = matplotlib.colormaps[HEIGHT_CMAP]
    for parts, style in layers:
        for p in parts:
            kw = style
            if heights is not None and style is REAL:
                kw = {**REAL, "facecolor": cmap(heights(part_top(p)))}
            if isinstance(p, CylinderPart):
                ax.add_patch(Circle(tuple(p.xy), p.radius, **kw))
            else:
                ax.add_patch(Polygon(_box_footprint(p), closed=True, **kw))
    for g in track.gates:
        c, n = np.asarray(g.center), g.normal
        ax.annotate(
            "",
            xy=(c[0] + 0.4 * n[0], c[1] + 0.4 * n[1]),
            xytext=(c[0], c[1]),
            arrowprops={"arrowstyle": "->", "color": "tab:blue" if not g.one_way else "tab:purple"},
        )
        ax.text(c[0], c[1], f" {g.id}", fontsize=8, color="tab:blue")
    sx, sy, _ = track.start_pos
    ax.plot([sx], [sy], marker="s", color="tab:green", label="start")
    if track.goal is not None:
        ax.plot(
            [track.goal[0]],
            [track.goal[1]],
            marker="*",
            color="tab:orange",
            markersize=10,
            label="goal",
        )
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def _cylinder_lines(ax, p: CylinderPart, color: str, alpha: float) -> None:
    t = np.linspace(0, 2 * np.pi, 24)
    x = p.xy[0] + p.radius * np.cos(t)
    y = p.xy[1] + p.radius * np.sin(t)
    for z in (p.z_low, p.z_high):
        ax.plot(x, y, np.full_like(t, z), color=color, alpha=alpha, linewidth=0.6)
    for k in range(0, 24, 6):
        ax.plot(
            [x[k], x[k]], [y[k], y[k]], [p.z_low, p.z_high], color=color, alpha=alpha, linewidth=0.6
        )


def _box_lines(ax, p: BoxPart, color: str, alpha: float) -> None:
    c = _box_corners(p)
    for i in range(8):
        for j in range(i + 1, 8):
            if bin(i ^ j).count("1") == 1:  # corners differing in one sign share an edge
                ax.plot(*zip(c[i], c[j], strict=True), color=color, alpha=alpha, linewidth=0.6)


def draw_track_3d(ax, track: Track, inflated: bool = True) -> None:
    """3D wireframe: real parts dark, inflated parts faint red."""
    layers = [(track_parts(track, inflated=False), "0.2", 0.9)]
    if inflated:
        layers.append((track_parts(track, inflated=True), "tab:red", 0.3))
    for parts, color, alpha in layers:
        for p in parts:
            if isinstance(p, CylinderPart):
                _cylinder_lines(ax, p, color, alpha)
            else:
                _box_lines(ax, p, color, alpha)
    lo, hi = track.arena.low, track.arena.high
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")


def draw_path_top(ax, pts: np.ndarray, **kw) -> None:
    pts = np.asarray(pts, dtype=float).reshape(-1, 3)
    kw = {"color": "tab:blue", "linewidth": 1.5, **kw}
    ax.plot(pts[:, 0], pts[:, 1], **kw)


def draw_path_height_top(ax, pts: np.ndarray, norm, **kw):
    """A path in the top view coloured by its height (segment mid-points) on `norm`; returns
    the collection, for a colour bar."""
    from matplotlib.collections import LineCollection

    pts = np.asarray(pts, dtype=float).reshape(-1, 3)
    segs = np.stack([pts[:-1, :2], pts[1:, :2]], axis=1)
    kw = {"linewidths": 2.0, "cmap": HEIGHT_CMAP, **kw}
    lc = LineCollection(segs, norm=norm, **kw)
    lc.set_array(0.5 * (pts[:-1, 2] + pts[1:, 2]))
    ax.add_collection(lc)
    return lc


def height_colorbar(fig, ax, mappable) -> None:
    fig.colorbar(
        mappable, ax=ax, label="height z [m] (path, and top of each part)", shrink=0.8, pad=0.02
    )


def draw_path_3d(ax, pts: np.ndarray, **kw) -> None:
    pts = np.asarray(pts, dtype=float).reshape(-1, 3)
    kw = {"color": "tab:blue", "linewidth": 1.5, **kw}
    ax.plot(pts[:, 0], pts[:, 1], pts[:, 2], **kw)


def draw_tree_top(ax, edges: np.ndarray, **kw) -> None:
    """A planner's tree, (E, 2, 3) edges, as thin lines in the top view."""
    from matplotlib.collections import LineCollection

    edges = np.asarray(edges, dtype=float).reshape(-1, 2, 3)
    kw = {"colors": "0.6", "linewidths": 0.3, "alpha": 0.6, **kw}
    ax.add_collection(LineCollection(edges[:, :, :2], **kw))


def draw_tree_3d(ax, edges: np.ndarray, **kw) -> None:
    from mpl_toolkits.mplot3d.art3d import Line3DCollection

    edges = np.asarray(edges, dtype=float).reshape(-1, 2, 3)
    kw = {"colors": "0.6", "linewidths": 0.3, "alpha": 0.5, **kw}
    ax.add_collection3d(Line3DCollection(edges, **kw))


def plot_plan(plan, out: str, tree: bool = False) -> None:
    """Top view and 3D of a `RacePlan`: track (real and inflated), optional trees, the path
    (top view: coloured by height; 3D: in the planner's colour, as in the report's plots)."""
    from experiments.palette import planner_color

    fig = plt.figure(figsize=(13, 6))
    ax = fig.add_subplot(1, 2, 1)
    ax3 = fig.add_subplot(1, 2, 2, projection="3d")
    norm = height_norm(plan.track)
    draw_track_top(ax, plan.track, inflated=True, heights=norm)
    draw_track_3d(ax3, plan.track, inflated=True)
    if tree:
        for res in plan.results:
            if res.tree is not None and len(res.tree):
                draw_tree_top(ax, res.tree)
                draw_tree_3d(ax3, res.tree)
    if len(plan.waypoints):
        for i, j in plan.gate_segments:  # a green halo under the gate crossings
            seg = plan.waypoints[[i, j]]
            draw_path_top(ax, seg, color="0.7", linewidth=5)
            draw_path_3d(ax3, seg, color="tab:green", linewidth=2.5)
        lc = draw_path_height_top(ax, plan.waypoints, norm, label=plan.planner)
        height_colorbar(fig, ax, lc)
        draw_path_3d(ax3, plan.waypoints, color=planner_color(plan.planner), label=plan.planner)
    status = f"length {plan.length:.2f} m" if plan.solved else f"UNSOLVED: {plan.failure}"
    ax.set_title(f"{plan.track.name}: {plan.planner} (seed {plan.seed}), {status}", fontsize=9)
    ax.legend(loc="upper right", fontsize=7)
    fig.tight_layout()
    save_figure(fig, out, label=f"--plot {out}", dpi=120)
    plt.close(fig)
