"""Is a track flyable in principle? Checks on a loaded `Track`, and its printable summary.

The readers already reject what a file cannot mean (wrong types, NaN, negative sizes, unknown
keys). Here the questions are geometric, asked of the same inflated `World` every planner uses:
can the drone take off, reach each gate's approach points, fly straight through each opening,
and hover at the goal? Each problem is one "file: key: message" line.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from collision.gates import DEFAULT_APPROACH, approach_points, free_opening, opening_bottom
from collision.parts import BoxPart, track_parts
from collision.track import Arena, Track
from collision.world import World
from experiments.tracks.errors import Problems
from experiments.tracks.fields import LIMIT, in_range


def _fmt(p) -> str:
    return "(" + ", ".join(f"{float(v):.3g}" for v in p) + ")"


def _model_checks(track: Track, r: Problems) -> bool:
    """What a reader guarantees, checked again for tracks built in code. False = stop here."""
    numbers = [*track.arena.low, *track.arena.high, *track.start_pos, track.start_yaw]
    numbers += list(track.goal or ())
    for g in track.gates:
        k = g.kind
        numbers += [*g.center, g.yaw, g.roll, g.pitch]
        sizes = (k.center_height, k.opening, k.frame_width, k.frame_depth, k.support_radius)
        if not all(math.isfinite(v) and v > 0 for v in sizes):
            r.add(f"gate_types.{g.type_name}", f"sizes must be finite and > 0, got {sizes}")
    for i, o in enumerate(track.obstacles):
        numbers += [*o.pos]
        if not (
            math.isfinite(o.radius) and o.radius > 0 and math.isfinite(o.height) and o.height > 0
        ):
            r.add(f"obstacles[{i}]", f"radius and height must be > 0, got {o.radius}, {o.height}")
    m = track.margins
    if not all(
        math.isfinite(v) and v >= 0 for v in (m.safety, m.obstacle_uncertainty, m.gate_uncertainty)
    ):
        r.add("margins", f"margins must be finite and >= 0, got {m}")
    sizes = [v for g in track.gates for v in dataclasses.astuple(g.kind) if v is not None]
    sizes += [v for o in track.obstacles for v in (o.radius, o.height)]
    if not all(in_range(float(v)) for v in numbers + sizes):
        r.add("", f"every number must be finite and within +-{LIMIT:g} (metres or radians)")
    if any(lo >= hi for lo, hi in zip(track.arena.low, track.arena.high, strict=True)):
        r.add("arena", "low must be below high on every axis")
    if track.arena.low[2] < 0:  # the contract: nothing is planned or flown underground
        r.add(
            "arena.low",
            f"z = {track.arena.low[2]:g} is below the ground: the arena's floor "
            "must be at z = 0 or above",
        )
    for i, g in enumerate(track.gates):
        bottom = opening_bottom(g)
        if bottom <= 0:
            r.add(
                f"gates[{i}] (id {g.id})",
                f"the opening reaches below the ground: its lower "
                f"edge is at z = {bottom:g} (centre z {g.center[2]:g} - opening / 2); it must "
                "be above 0",
            )
    ids = [g.id for g in track.gates]
    for gid in sorted({i for i in ids if ids.count(i) > 1}):
        r.add("gates", f"duplicate gate id {gid}")
    if not track.gates:
        r.add("gates", "no gates")
    for x in track.order:
        if x not in ids:
            r.add("order", f"gate id {x} is not defined in [[gates]]")
    return not r.items and not r.more


def _names(world: World, p0: np.ndarray, p1: np.ndarray, skip: str = "") -> list[str]:
    if not world.segment_collides(p0, p1):
        return []  # the usual answer, from the planner's own compiled test (no other compile)
    hits = world.segments_hit_parts(p0[None, :], p1[None, :])[0]
    return [
        n
        for n, h in zip(world.part_names, hits, strict=True)
        if h and not (skip and n.startswith(skip))
    ]


def _point_problem(world: World, arena: Arena, p: np.ndarray) -> str:
    """'' if the point is free and in the arena, else what is wrong with it."""
    if not arena.contains(p):
        return f"{_fmt(p)} is outside the arena"
    names = _names(world, p, p)
    if names:
        return f"{_fmt(p)} is inside {', '.join(names)} (inflated)"
    return ""


POLICIES = ("inflate", "nominal", "replan")  # how a race meets uncertainty (RaceSettings)


def validate_track(
    track: Track, approach: float = DEFAULT_APPROACH, uncertainty: str | None = None
) -> list[str]:
    """Every reason `track` cannot be flown in principle; [] when it can.

    `uncertainty` names the policy the track is checked for: "inflate" checks the world
    inflated by the margins' uncertainties (a gate closed by them is a problem), "nominal" and
    "replan" (and None, what `load_track` asks) the nominal world with the safety margin only,
    so a track whose gates close only under inflation is valid, and `policies` says which
    policies can fly it.
    """
    if uncertainty not in (None, *POLICIES):
        raise ValueError(f"uncertainty must be one of {POLICIES}, got {uncertainty!r}")
    if uncertainty != "inflate":
        track = track.nominal()
    r = Problems(track.source or track.name)
    if not _model_checks(track, r):
        return r.lines()
    world = World.from_track(track)
    real = World.from_parts(track_parts(track, inflated=False), track.arena)
    lo, hi = world.arena_low, world.arena_high

    start = np.asarray(track.start_pos, dtype=float)
    if not (lo[0] <= start[0] <= hi[0] and lo[1] <= start[1] <= hi[1]):
        r.add(
            "start.pos",
            f"x, y of {_fmt(start)} outside the arena x [{lo[0]:g}, {hi[0]:g}], "
            f"y [{lo[1]:g}, {hi[1]:g}]",
        )
    elif start[2] < 0:
        r.add("start.pos", f"z = {start[2]:g} is below the ground")
    else:
        inside = _names(real, start, start)
        if inside:
            r.add("start.pos", f"{_fmt(start)} is inside {', '.join(inside)}")
        takeoff = track.takeoff_point
        what = _point_problem(world, track.arena, takeoff)
        if what:
            r.add("start.pos", f"takeoff point {what}")
        else:
            climb_from = start.copy()
            climb_from[2] = min(max(start[2], lo[2]), takeoff[2])
            hit = _names(world, climb_from, takeoff)
            if hit:
                r.add(
                    "start.pos",
                    f"the climb to the takeoff point {_fmt(takeoff)} hits "
                    f"{', '.join(hit)} (inflated)",
                )

    if track.goal is not None:
        what = _point_problem(world, track.arena, np.asarray(track.goal, dtype=float))
        if what:
            r.add("goal.pos", what)

    g_inflation = track.margins.gate_inflation
    for i, gate in enumerate(track.gates):
        key = f"gates[{i}] (id {gate.id})"
        if free_opening(gate, track.margins) <= 0:
            r.add(
                key,
                f"opening {gate.kind.opening:g} m leaves no free passage after inflation "
                f"{g_inflation:g} m on each side (margins.safety + gate_uncertainty)",
            )
            continue
        before, after = approach_points(gate, approach)
        bad = False
        for label, pt in (("before", before), ("after", after)):
            what = _point_problem(world, track.arena, pt)
            if what:
                r.add(key, f"approach point {label} the gate {what}")
                bad = True
        if bad:
            continue
        hit = _names(world, before, after)
        if hit:
            r.add(
                key,
                f"the opening is blocked: the centre line {_fmt(before)} -> "
                f"{_fmt(after)} hits {', '.join(hit)} (inflated)",
            )
    return r.lines()


def policies(track: Track, approach: float = DEFAULT_APPROACH) -> dict[str, list[str]]:
    """Each uncertainty policy and the problems that keep it from flying `track` ([] = it can).
    Only inflate can differ: nominal and replan plan on the same nominal world."""
    nominal = validate_track(track, approach, "nominal")
    return {
        "inflate": validate_track(track, approach, "inflate"),
        "nominal": nominal,
        "replan": list(nominal),
    }


def planned_track(track: Track, approach: float = DEFAULT_APPROACH) -> Track:
    """The track as the first policy able to fly it plans on: itself (inflate), else its
    nominal form (nominal, replan); for tools and tests that plan every shipped track."""
    return track if not validate_track(track, approach, "inflate") else track.nominal()


def policies_line(track: Track, approach: float = DEFAULT_APPROACH) -> str:
    """`policies  inflate, nominal, replan` or which cannot, and the first reason."""
    found = policies(track, approach)
    ok = [k for k, v in found.items() if not v]
    line = f"  policies  {', '.join(ok) or 'none'}"
    for k, v in found.items():
        if v:
            line += f"; not {k}: {v[0].split(': ', 1)[-1]}"
    return line


def _uncertainty_text(track: Track) -> str:
    u = track.uncertainty
    if u.exact:
        return f"none (poses exact; sensor_range {u.sensor_range:g} m)"

    def worst(bounds) -> str:
        if not bounds:
            return "exact"
        axes = [max(b.largest(i) for b in bounds) for i in range(6)]
        text = f"+-{axes[0]:g}/{axes[1]:g}/{axes[2]:g} m, yaw +-{axes[3]:g} rad"
        if axes[4] or axes[5]:
            text += f", roll +-{axes[4]:g}, pitch +-{axes[5]:g} rad"
        return text

    text = f"gates {worst(u.gates)}; poles {worst(u.obstacles)}; sensor_range {u.sensor_range:g} m"
    if not u.start.exact:
        text += f"; start {worst([u.start])}"
    v = u.vehicle
    if not v.exact:
        text += (
            f"; mass {v.mass[0]:+g}..{v.mass[1]:+g} kg, inertia {list(v.inertia[0])}.."
            f"{list(v.inertia[1])} kg m^2, action noise sd {v.action_noise:g} "
            f"({v.action_noise_on}), force {list(v.force[0])}..{list(v.force[1])} N"
        )
    if not u.per_trial:
        text += "; reseed_on_reset: every trial flies trial 0's draw"
    return text


def inflation_lines(track: Track) -> list[str]:
    """What the inflate policy grows each object by (safety + its uncertainty), per part
    where they differ: the cover of the object's pose bounds (`collision.cover`)."""
    from collision.gates import gate_parts
    from collision.parts import pole_part
    from collision.shapes import CylinderPart

    m, u = track.margins, track.uncertainty
    lines = []
    for i, g in enumerate(track.gates):
        grown = gate_parts(g, m.safety, u.gate(i) if m.cover else None, m.gate_uncertainty)
        real = gate_parts(g)
        grows: dict[str, float] = {}
        for a, b in zip(grown, real, strict=True):
            part = a.name.removeprefix(f"gate {g.id} ")
            if isinstance(a, CylinderPart):
                grows[part] = max(a.radius - b.radius, a.z_high - b.z_high)
            else:
                grows[part] = float(a.half[0] - b.half[0])
        bars = max(v for k, v in grows.items() if k.endswith("bar"))
        text = f"bars {bars:.3f} m"
        if "support" in grows:
            text += f", support {grows['support']:.3f} m"
        lines.append(f"    gate {g.id:>3}  {text}")
    for j, o in enumerate(track.obstacles):
        a, b = pole_part(j + 1, o, m, u.obstacle(j)), pole_part(j + 1, o)
        lines.append(
            f"    pole {j + 1:>3}  {a.radius - b.radius:.3f} m across, "
            f"{a.z_high - b.z_high:.3f} m on top"
        )
    return lines


def track_summary(track: Track) -> str:
    """A short human-readable description: gates, parts after inflation, margins, arena."""
    parts = World.from_track(track).parts
    boxes = sum(isinstance(p, BoxPart) for p in parts)
    m = track.margins
    lo, hi = track.arena.low, track.arena.high
    lines = [
        f"track {track.name!r} ({track.source})" if track.source else f"track {track.name!r}",
        f"  arena     x [{lo[0]:g}, {hi[0]:g}]  y [{lo[1]:g}, {hi[1]:g}]  z [{lo[2]:g}, {hi[2]:g}]",
        f"  start     {_fmt(track.start_pos)}  takeoff point {_fmt(track.takeoff_point)}",
        f"  goal      {_fmt(track.goal) if track.goal is not None else 'none'}",
        f"  margins   safety {m.safety:g}  obstacle_uncertainty {m.obstacle_uncertainty:g}  "
        f"gate_uncertainty {m.gate_uncertainty:g}  (at least: each object's own below)",
        f"  uncertain {_uncertainty_text(track)}",
        f"  order     {list(track.order)}",
        f"  gates     {len(track.gates)}",
    ]
    for g in track.gates:
        lines.append(
            f"    {g.id:>3}  {g.type_name:<8} centre {_fmt(g.center)}  yaw "
            f"{g.yaw:+.3f} rad ({math.degrees(g.yaw):+.1f} deg)"
            f"{'  one-way' if g.one_way else ''}"
        )
    lines.append(f"  poles     {len(track.obstacles)}")
    lines.append(
        f"  parts     {len(parts)} after inflation ({boxes} boxes, {len(parts) - boxes} cylinders)"
    )
    lines.append("  inflation (inflate policy: safety + the cover of each object's bounds)")
    lines += inflation_lines(track)
    for w in track.warnings:
        lines.append(f"  warning   {w}")
    return "\n".join(lines)
