"""Free-space halfspaces around points: the racing line's obstacle constraints, made linear.

Every inflated part is convex, so the plane through a part's nearest point to a free point p,
normal to p minus that point, has p on one side and the whole part on the other. A node kept on
the free side of the planes of all parts near it is free; the planes are recomputed at each new
solution (sequential convex programming), and because a node's new planes are at least as far
from it as the ones it satisfied, every round's solution stays feasible for the next: the lap
time can only go down. The planes keep the line in the plan's homotopy (which side of each pole).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from collision.parts import BoxPart, Part


def nearest_points(points: np.ndarray, part: Part) -> np.ndarray:
    """(N, 3): the point of `part` (a solid) nearest each of `points`."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    if isinstance(part, BoxPart):
        local = np.clip((p - part.center) @ part.axes.T, -part.half, part.half)
        return part.center + local @ part.axes
    d = p[:, :2] - part.xy
    r = np.linalg.norm(d, axis=1)
    scale = np.minimum(1.0, part.radius / np.maximum(r, 1e-12))
    xy = part.xy + d * scale[:, None]
    z = np.clip(p[:, 2], part.z_low, part.z_high)
    return np.column_stack([xy, z])


@dataclass(frozen=True)
class Halfspaces:
    """Rows n_i . p[node_i] >= b_i (n_i unit): the free side of a part near node_i."""

    node: np.ndarray  # (K,) int
    normal: np.ndarray  # (K, 3)
    offset: np.ndarray  # (K,)
    part: np.ndarray  # (K,) int, index into the parts


def halfspaces(
    points: np.ndarray, parts: Sequence[Part], reach: float, margin: np.ndarray
) -> Halfspaces:
    """The planes of every part within `reach` of each point, pushed out by `margin[node]`.

    A point inside a part (it should never be) gets the plane of the part's nearest face with
    the normal pointing out, which the solver then has to satisfy.
    """
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    nodes, normals, offsets, which = [], [], [], []
    for j, part in enumerate(parts):
        q = nearest_points(p, part)
        d = p - q
        dist = np.linalg.norm(d, axis=1)
        near = np.nonzero(dist < reach)[0]
        if not len(near):
            continue
        n = np.zeros((len(near), 3))
        ok = dist[near] > 1e-9
        n[ok] = d[near][ok] / dist[near][ok, None]
        if (~ok).any():  # inside or on the surface: push out through the nearest face
            n[~ok] = _outward(p[near][~ok], part)
            q[near[~ok]] = p[near][~ok]
        nodes.append(near)
        normals.append(n)
        offsets.append(np.sum(n * q[near], axis=1) + margin[near])
        which.append(np.full(len(near), j))
    if not nodes:
        z = np.zeros(0)
        return Halfspaces(z.astype(int), np.zeros((0, 3)), z, z.astype(int))
    return Halfspaces(
        np.concatenate(nodes),
        np.concatenate(normals),
        np.concatenate(offsets),
        np.concatenate(which),
    )


def _outward(p: np.ndarray, part: Part) -> np.ndarray:
    """Unit normals of the faces nearest points inside `part`."""
    if isinstance(part, BoxPart):
        local = (p - part.center) @ part.axes.T
        slack = part.half - np.abs(local)
        k = np.argmin(slack, axis=1)
        n_local = np.zeros_like(local)
        n_local[np.arange(len(p)), k] = np.where(local[np.arange(len(p)), k] >= 0, 1.0, -1.0)
        return n_local @ part.axes
    d = p[:, :2] - part.xy
    r = np.linalg.norm(d, axis=1)
    side = part.radius - r
    top = part.z_high - p[:, 2]
    out = np.zeros((len(p), 3))
    radial = side <= top
    safe = np.maximum(r, 1e-12)
    out[radial, :2] = np.where(r[radial, None] > 1e-12, d[radial] / safe[radial, None], [1, 0])
    out[~radial, 2] = 1.0
    return out
