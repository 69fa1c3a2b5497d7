"""The track model: plain frozen values every package imports.

File formats live in `experiments.tracks`; this module knows nothing of them. A gate carries its
resolved `GateType` and its centre in 3D, so consumers never look a type up again.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from collision.gates import gate_frame, gate_inflation

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class GateType:
    center_height: float
    opening: float
    frame_width: float
    frame_depth: float
    support_radius: float


PREDEFINED_GATE_TYPES: dict[str, GateType] = {
    "tall": GateType(1.0, 0.40, 0.05, 0.05, 0.05),
    "low": GateType(0.525, 0.40, 0.05, 0.05, 0.05),
}


@dataclass(frozen=True)
class Gate:
    """A square gate frame on a stand; flight through it goes along `normal`."""

    id: int
    center: Vec3
    yaw: float
    type_name: str
    kind: GateType
    one_way: bool = False

    @property
    def normal(self) -> np.ndarray:
        """The direction of flight through the gate (`collision.gates.gate_frame`'s n)."""
        return gate_frame(self.yaw)[1]

    @property
    def u(self) -> np.ndarray:
        """In-plane horizontal axis (left/right bars lie at -/+ u)."""
        return gate_frame(self.yaw)[0]

    @property
    def frame(self) -> np.ndarray:
        """Rows u, n, w: the gate frame used by the contract's part table."""
        return gate_frame(self.yaw)


@dataclass(frozen=True)
class Obstacle:
    """A vertical pole standing on the ground."""

    pos: tuple[float, float]
    radius: float = 0.05
    height: float = 1.05


@dataclass(frozen=True)
class Margins:
    safety: float = 0.10
    obstacle_uncertainty: float = 0.0
    gate_uncertainty: float = 0.0

    @property
    def gate_inflation(self) -> float:
        return gate_inflation(self)

    @property
    def obstacle_inflation(self) -> float:
        return self.safety + self.obstacle_uncertainty


DEFAULT_SENSOR_RANGE = 0.7  # m: lsy_drone_racing's env.sensor_range, used when a file gives none


@dataclass(frozen=True)
class PoseBounds:
    """Uniform bounds on an object's true pose around its nominal one: offsets on x, y, z (m)
    and yaw (rad), each drawn independently from [low, high]. All zero: the pose is exact."""

    low: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    high: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)

    @classmethod
    def symmetric(
        cls, x: float = 0.0, y: float = 0.0, z: float = 0.0, yaw: float = 0.0
    ) -> PoseBounds:
        return cls((-x, -y, -z, -yaw), (x, y, z, yaw))

    @property
    def exact(self) -> bool:
        return not any(self.low) and not any(self.high)

    def position_bound(self, axes: int = 3) -> float:
        """The largest |offset| over the first `axes` position axes: the inflation it needs."""
        return max(abs(v) for v in (*self.low[:axes], *self.high[:axes]))


EXACT = PoseBounds()


@dataclass(frozen=True)
class Uncertainty:
    """Where every object may truly be, and how near the drone must come to see it.

    `gates[i]` bounds `track.gates[i]`, `obstacles[j]` bounds `track.obstacles[j]` (shorter
    tuples, or empty ones, mean exact poses for the rest). An object's true pose is observed
    when the drone's centre is closer than `sensor_range` to the object's true position in x
    and y (a gate's centre, a pole's axis), lsy_drone_racing's rule; until then the nominal pose
    is all a planner may use.
    """

    gates: tuple[PoseBounds, ...] = ()
    obstacles: tuple[PoseBounds, ...] = ()
    sensor_range: float = DEFAULT_SENSOR_RANGE

    def gate(self, index: int) -> PoseBounds:
        return self.gates[index] if index < len(self.gates) else EXACT

    def obstacle(self, index: int) -> PoseBounds:
        return self.obstacles[index] if index < len(self.obstacles) else EXACT

    @property
    def exact(self) -> bool:
        return all(b.exact for b in (*self.gates, *self.obstacles))


@dataclass(frozen=True)
class Arena:
    low: Vec3
    high: Vec3

    def contains(self, p: np.ndarray, margin: float = 0.0) -> bool | np.ndarray:
        """Is `p` (a point, or rows of points) inside the box grown by `margin` on every side?
        Boundary points are inside, NaN is outside; rows give one bool each."""
        p = np.asarray(p, dtype=float)
        lo, hi = np.subtract(self.low, margin), np.add(self.high, margin)
        inside = np.all((p >= lo) & (p <= hi), axis=-1)
        return bool(inside) if inside.ndim == 0 else inside


@dataclass(frozen=True)
class Track:
    name: str
    arena: Arena
    start_pos: Vec3
    gates: tuple[Gate, ...]
    obstacles: tuple[Obstacle, ...] = ()
    start_yaw: float = 0.0
    goal: Vec3 | None = None
    order: tuple[int, ...] = ()
    takeoff_height: float | None = None
    margins: Margins = field(default_factory=Margins)
    description: str = ""
    source: str = ""
    uncertainty: Uncertainty = field(default_factory=Uncertainty)

    def __post_init__(self) -> None:
        if not self.order:
            object.__setattr__(self, "order", tuple(sorted(g.id for g in self.gates)))

    def gate(self, gate_id: int) -> Gate:
        for g in self.gates:
            if g.id == gate_id:
                return g
        raise KeyError(f"no gate with id {gate_id}")

    def nominal(self) -> Track:
        """The track as planned without inflating for uncertainty: the margins keep only the
        safety margin (the "nominal" and "replan" policies' world)."""
        from dataclasses import replace

        return replace(self, margins=Margins(self.margins.safety))

    @property
    def takeoff_point(self) -> np.ndarray:
        """First planned point: `takeoff_height` above the start (default: first gate's height)."""
        x, y, z = self.start_pos
        if self.takeoff_height is not None:
            return np.array([x, y, z + self.takeoff_height])
        return np.array([x, y, self.gate(self.order[0]).center[2]])
