"""The analytic clearance against python-fcl's `fcl.distance` on the same parts."""

from __future__ import annotations

import fcl
import numpy as np
import pytest

from collision.parts import BoxPart, CylinderPart, track_parts
from experiments.tracks import default_track_path, load_track
from planners.motion.clearance import min_clearance, part_distances

RADIUS = 1e-4  # fcl measures between shapes: a tiny sphere stands in for the point


def _fcl_object(part):
    if isinstance(part, BoxPart):
        shape = fcl.Box(*(2 * np.asarray(part.half)))
        rot = np.asarray(part.axes).T
        if np.linalg.det(rot) < 0:  # a box is symmetric: flip one axis to get a rotation
            rot[:, 0] = -rot[:, 0]
        return fcl.CollisionObject(shape, fcl.Transform(rot, np.asarray(part.center)))
    h = part.z_high - part.z_low
    centre = np.array([part.xy[0], part.xy[1], 0.5 * (part.z_low + part.z_high)])
    return fcl.CollisionObject(fcl.Cylinder(part.radius, h), fcl.Transform(centre))


def _fcl_distance(point, obj) -> float:
    probe = fcl.CollisionObject(fcl.Sphere(RADIUS), fcl.Transform(np.asarray(point)))
    return fcl.distance(probe, obj, fcl.DistanceRequest(), fcl.DistanceResult()) + RADIUS


@pytest.mark.parametrize("inflated", [True, False])
def test_matches_fcl_outside_every_part(inflated):
    track = load_track(default_track_path())
    parts = track_parts(track, inflated=inflated)
    rng = np.random.default_rng(7)
    pts = rng.uniform([-3.5, -3.5, 0.0], [3.5, 3.5, 2.0], size=(150, 3))
    ours = part_distances(pts, parts)
    objs = [_fcl_object(p) for p in parts]
    checked = 0
    for i, p in enumerate(pts):
        for j, obj in enumerate(objs):
            if ours[i, j] > 2 * RADIUS:
                assert ours[i, j] == pytest.approx(_fcl_distance(p, obj), abs=2e-4)
                checked += 1
    assert checked > 1000


def test_signed_inside_and_nearest_part():
    box = BoxPart("box", np.zeros(3), np.eye(3), np.array([1.0, 0.5, 0.25]))
    cyl = CylinderPart("cyl", np.array([5.0, 0.0]), 0.5, 0.0, 2.0)
    d = part_distances(
        np.array([[0, 0, 0.0], [5, 0, 1.9], [0, 0, 1.25], [5.0, 1.5, 1.0]]), [box, cyl]
    )
    assert d[0, 0] == pytest.approx(-0.25)  # inside: minus the depth
    assert d[1, 1] == pytest.approx(-0.1)
    assert d[2, 0] == pytest.approx(1.0)
    assert d[3, 1] == pytest.approx(1.0)
    dist, name, idx = min_clearance(np.array([[0, 0, 2.0], [5, 0.8, 1.0]]), [box, cyl])
    assert (name, idx) == ("cyl", 1) and dist == pytest.approx(0.3)
