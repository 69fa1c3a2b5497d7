"""Segment families for the equivalence tests: random ones and the hard cases, per part.

Every family is built from a world's parts (boxes in their own frame, cylinders around their
axis) so it follows whatever tracks are shipped. All randomness flows from the given seed.
"""

from __future__ import annotations

import numpy as np

from collision import World
from collision.parts import BoxPart, CylinderPart

# offsets from a surface: on it, just inside/outside at several scales, and well clear
OFFSETS = np.array([0.0, 1e-9, -1e-9, 1e-7, -1e-7, 1e-6, -1e-6, 2e-5, -2e-5, 1e-3, -1e-3, 0.05])


def random_segments(world: World, n: int, rng: np.random.Generator) -> tuple:
    """Half spread over (and a little beyond) the arena, half concentrated near parts."""
    lo, hi = world.arena_low - 0.1, world.arena_high + 0.1
    n_far = n // 2
    a = rng.uniform(lo, hi, (n_far, 3))
    long_ = rng.uniform(lo, hi, (n_far // 4, 3))
    short = a[n_far // 4 :] + rng.normal(0.0, 0.4, (n_far - n_far // 4, 3))
    b = np.concatenate([long_, short])
    n_near = n - n_far
    boxes = [p.aabb() for p in world.parts]
    k = rng.integers(0, len(boxes), n_near)
    plo = np.array([boxes[i][0] for i in k]) - 0.15
    phi = np.array([boxes[i][1] for i in k]) + 0.15
    c = rng.uniform(plo, phi, (n_near, 3))
    d = c + rng.normal(0.0, 0.25, (n_near, 3)) * rng.choice([0.02, 1.0, 3.0], (n_near, 1))
    return np.concatenate([a, c]), np.concatenate([b, d])


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def cylinder_families(c: CylinderPart, rng: np.random.Generator) -> dict[str, tuple]:
    """Grazing tangents, caps, inside, vertical, in-cap-plane, zero length, for one cylinder."""
    cx, cy, r, z0, z1 = float(c.xy[0]), float(c.xy[1]), c.radius, c.z_low, c.z_high
    h = z1 - z0
    fam: dict[str, list] = {}

    def add(name, a, b):
        fam.setdefault(name, []).append((np.asarray(a, float), np.asarray(b, float)))

    for off in OFFSETS:
        for _ in range(3):
            phi = rng.uniform(0, 2 * np.pi)
            radial = np.array([np.cos(phi), np.sin(phi), 0.0])
            tangent = np.array([-np.sin(phi), np.cos(phi), 0.0])
            z = rng.uniform(z0, z1)
            p = np.array([cx, cy, z]) + (r + off) * radial
            s = rng.uniform(0.05, 1.0)
            add("cylinder grazing tangent", p - s * tangent, p + s * tangent)
            tilt = _unit(tangent + np.array([0, 0, rng.uniform(-1, 1)]))
            add("cylinder grazing tangent", p - s * tilt, p + s * tilt)
            # vertical segment at radius r + off, crossing the whole height or part of it
            add("vertical", p + [0, 0, -z + z0 - 0.1], p + [0, 0, z1 - z + 0.2])
            add("vertical", p, p + [0, 0, rng.uniform(-0.3, 0.3)])
            # top cap plane: horizontal segment at z1 + off through the axis region
            q = np.array([cx, cy, z1 + off]) + rng.uniform(-0.5, 0.5) * r * radial
            add("in cap plane", q - 2 * r * tangent, q + rng.uniform(0, 2 * r) * tangent)
            # bottom plane too
            q[2] = z0 + off
            add("in cap plane", q - 2 * r * tangent, q + rng.uniform(0, 2 * r) * tangent)
            # vertical from above ending just above / on / below the top
            ax = np.array([cx, cy, 0.0]) + rng.uniform(0, 1) * r * radial
            add("vertical through top", ax + [0, 0, z1 + 0.5], ax + [0, 0, z1 + off])
            # zero length on the side wall and on the top cap
            add("zero length", p, p)
            add("zero length", [ax[0], ax[1], z1 + off], [ax[0], ax[1], z1 + off])
    for _ in range(40):
        phi = rng.uniform(0, 2 * np.pi)
        radial = np.array([np.cos(phi), np.sin(phi), 0.0])
        inner = np.array([cx, cy, 0.0]) + rng.uniform(0, 0.9) * r * radial
        # through the top cap only (enters the cap, ends inside, never meets the side wall)
        add(
            "through cap",
            inner + [0, 0, z1 + 0.3],
            inner + [rng.normal(0, 0.01 * r), rng.normal(0, 0.01 * r), z1 - 0.3 * h],
        )
        # through both caps (long, steep, inside the radius the whole way)
        add("through both caps", inner + [0, 0, z0 - 0.2], inner + [0, 0, z1 + 0.2])
        # wholly inside
        a = inner + [0, 0, rng.uniform(z0 + 0.01 * h, z1 - 0.01 * h)]
        b = (
            np.array([cx, cy, 0])
            + rng.uniform(0, 0.9) * r * np.array([np.cos(phi + 1), np.sin(phi + 1), 0.0])
            + [0, 0, rng.uniform(z0, z1)]
        )
        add("wholly inside", a, b)
        # one endpoint inside, the other far away
        add("endpoint inside", a, a + rng.normal(0, 1.0, 3))
        # over the top edge: enters through the cap, leaves through the side
        rim = np.array([cx, cy, z1]) + r * radial
        add("through cap", rim + [0, 0, 0.1] - 0.2 * radial, rim + [0, 0, -0.1] + 0.2 * radial)
    return {k: (np.array([a for a, _ in v]), np.array([b for _, b in v])) for k, v in fam.items()}


def box_families(b: BoxPart, rng: np.random.Generator) -> dict[str, tuple]:
    """Grazing, parallel, in-plane, edges, corners, inside, zero length, for one box."""
    h = np.asarray(b.half, dtype=float)
    fam: dict[str, list] = {}

    def add(name, a, q):
        fam.setdefault(name, []).append((np.asarray(a, float), np.asarray(q, float)))

    for k in range(3):
        j, m = (k + 1) % 3, (k + 2) % 3
        for sign in (-1.0, 1.0):
            for off in OFFSETS:
                for _ in range(2):
                    p = rng.uniform(-h, h)
                    p[k] = sign * (h[k] + off)
                    d = np.zeros(3)
                    d[j], d[m] = rng.normal(size=2)
                    d = _unit(d)
                    s = 1.5 * np.linalg.norm(h)
                    # parallel to the face (lying in its plane when off == 0)
                    add("in / parallel to face plane", p - s * d, p + s * d)
                    # short, lying in the plane, wholly within the face
                    add("in / parallel to face plane", p, p + 0.3 * h[j] * d)
                    # grazing: slightly tilted, touching the face at one point
                    tilt = d.copy()
                    tilt[k] = -sign * 0.01
                    add("box grazing tangent", p - s * tilt, p)
                    # along an edge (and just off it)
                    e = np.zeros(3)
                    e[k] = sign * (h[k] + off)
                    e[j] = rng.choice([-1, 1]) * (h[j] + rng.choice(OFFSETS))
                    dm = np.zeros(3)
                    dm[m] = 1.0
                    add("along edge", e - (h[m] + 0.1) * dm, e + rng.uniform(-h[m], h[m]) * dm)
                    # through (or near) a corner, from outside
                    corner = rng.choice([-1, 1], 3) * (h + rng.choice(OFFSETS, 3))
                    out = _unit(rng.normal(size=3))
                    add("corner", corner + 0.2 * out, corner - 0.2 * out)
                    add("corner", corner + 0.2 * out, corner)
                    add("zero length", p, p)
                    add("zero length", corner, corner)
    for _ in range(40):
        a = rng.uniform(-0.98 * h, 0.98 * h)
        q = rng.uniform(-0.98 * h, 0.98 * h)
        add("wholly inside", a, q)
        add("endpoint inside", a, a + rng.normal(0, 1.0, 3))
        axis = np.zeros(3)
        axis[rng.integers(3)] = 1.0
        add("endpoint inside", a, a + 3 * axis)
    axes = np.asarray(b.axes, dtype=float)
    center = np.asarray(b.center, dtype=float)

    def to_world(x):
        return center + x @ axes

    return {
        k: (to_world(np.array([a for a, _ in v])), to_world(np.array([q for _, q in v])))
        for k, v in fam.items()
    }


def hard_families(world: World, rng: np.random.Generator) -> dict[str, tuple]:
    """All hard-case families over all parts of `world`, merged by family name."""
    merged: dict[str, list] = {}
    for part in world.parts:
        if isinstance(part, BoxPart):
            fams = box_families(part, rng)
        else:
            fams = cylinder_families(part, rng)
        for name, seg in fams.items():
            merged.setdefault(name, []).append(seg)
    return {
        name: (np.concatenate([a for a, _ in v]), np.concatenate([b for _, b in v]))
        for name, v in merged.items()
    }
