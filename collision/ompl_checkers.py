"""The analytic checker handed to OMPL: a state validity checker and an exact motion validator.

OMPL's default motion validator samples a segment at `setStateValidityCheckingResolution` (a
fraction of the space's extent, not metres) and can step over a thin bar. Ours asks the compiled
kernel about the whole segment at once (`collision.kernel.segment_hits` on `World.geometry`,
called straight from the callback), so a motion is valid exactly when the straight segment
misses every inflated part and stays in the arena. Each call counts in `World.segment_checks`,
as the World's own methods count.

The Python bindings of ompl 2.0.1 call an overridden two-argument `checkMotion(s1, s2)` from
RRT*, RRTConnect, BIT* and FMT; the three-argument overload (with `lastValid`) is not exposed and
never written, so planners that rely on it (the KPIECE family's partial motions) only ever see
whole-motion answers. Build every OMPL object inside a function and drop it before exit: objects
held at module level together with Python callbacks make nanobind report leaked instances.

In 2D the space is (x, y) over the arena and a state is lifted to (x, y, altitude) before the
check, so a 2D plan at a fixed altitude is checked against the same 3D world.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from ompl import base as ob

from collision.kernel import point_hits, segment_hits
from collision.track import DEFAULT_DIMS
from collision.world import World


class _Lift:
    """State -> 3D point tuple: (x, y, z), or (x, y, altitude) in 2D."""

    def __init__(self, dims: int, altitude: float | None) -> None:
        if dims not in (2, 3):
            raise ValueError(f"dims must be 2 or 3, not {dims}")
        if dims == 2 and altitude is None:
            raise ValueError("a 2D space needs an altitude")
        self.dims = dims
        self.altitude = float(altitude) if altitude is not None else 0.0

    def __call__(self, s) -> tuple[float, float, float]:
        if self.dims == 3:
            return (s[0], s[1], s[2])
        return (s[0], s[1], self.altitude)


class AnalyticValidityChecker(ob.StateValidityChecker):
    """A state is valid when its point is in the arena and outside every inflated part."""

    def __init__(self, si: ob.SpaceInformation, world: World, lift: _Lift) -> None:
        super().__init__(si)
        self.world = world
        self.lift = lift
        self.calls = 0
        self._geo = world.geometry
        self._z = None if lift.dims == 3 else lift.altitude

    def isValid(self, state) -> bool:  # noqa: N802 (OMPL's name)
        self.calls += 1
        self.world.segment_checks += 1
        z = state[2] if self._z is None else self._z
        return not point_hits(state[0], state[1], z, self._geo)  # OMPL hands Python floats


class ExactMotionValidator(ob.MotionValidator):
    """A motion is valid when the whole straight segment is free: no sampling resolution."""

    def __init__(self, si: ob.SpaceInformation, world: World, lift: _Lift) -> None:
        super().__init__(si)
        self.world = world
        self.lift = lift
        self.calls = 0
        self.invalid = 0
        self._geo = world.geometry
        self._z = None if lift.dims == 3 else lift.altitude

    def checkMotion(self, s1, s2) -> bool:  # noqa: N802 (OMPL's name)
        self.calls += 1
        self.world.segment_checks += 1
        if self._z is None:
            z1, z2 = s1[2], s2[2]
        else:
            z1 = z2 = self._z
        hit = segment_hits(s1[0], s1[1], z1, s2[0], s2[1], z2, self._geo)
        if hit:
            self.invalid += 1
        return not hit


@dataclass
class OmplSpace:
    """What one planning run needs, kept together so the Python callbacks stay alive."""

    space: ob.RealVectorStateSpace
    si: ob.SpaceInformation
    checker: AnalyticValidityChecker
    validator: ExactMotionValidator
    dims: int
    altitude: float | None

    @property
    def checks(self) -> int:
        """Validator calls so far: states checked plus motions checked."""
        return self.checker.calls + self.validator.calls

    def state(self, point: Sequence[float]):
        """A new OMPL state at `point` (3D point; in 2D its z is ignored)."""
        s = self.si.allocState()
        for i in range(self.dims):
            s[i] = float(point[i])
        return s

    def point(self, state) -> np.ndarray:
        """The 3D point of an OMPL state (lifted in 2D)."""
        return np.array(self.checker.lift(state), dtype=float)


def make_space_information(
    world: World, dims: int = DEFAULT_DIMS, altitude: float | None = None
) -> OmplSpace:
    """A set-up `SpaceInformation` over the arena with the analytic checkers registered.

    3D: x, y, z bounded by the arena. 2D: x, y bounded by the arena, states lifted to
    `altitude`. Call inside a function and let the result go out of scope when done.
    """
    lift = _Lift(dims, altitude)
    if dims == 2 and not (world.arena_low[2] <= lift.altitude <= world.arena_high[2]):
        raise ValueError(f"altitude {altitude} is outside the arena")
    space = ob.RealVectorStateSpace(dims)
    bounds = ob.RealVectorBounds(dims)
    for i in range(dims):
        bounds.setLow(i, float(world.arena_low[i]))
        bounds.setHigh(i, float(world.arena_high[i]))
    space.setBounds(bounds)
    si = ob.SpaceInformation(space)
    checker = AnalyticValidityChecker(si, world, lift)
    validator = ExactMotionValidator(si, world, lift)
    si.setStateValidityChecker(checker)
    si.setMotionValidator(validator)
    si.setup()
    return OmplSpace(space, si, checker, validator, dims, altitude if dims == 2 else None)
