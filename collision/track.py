"""The track model: plain frozen values every package imports.

File formats live in `experiments.tracks`; this module knows nothing of them. A gate carries its
resolved `GateType` and its centre in 3D, so consumers never look a type up again.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from collision.gates import gate_inflation, gate_rotation

# The planning space's dimensions unless asked otherwise: x, y, z (2 = x, y at each leg's height).
# Its one home: the settings, the sweep's records and the planners' defaults read it from here.
DEFAULT_DIMS = 3

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class GateType:
    center_height: float
    opening: float
    frame_width: float
    frame_depth: float
    support_radius: float
    # None: the support is a vertical cylinder from the ground to the bottom bar (the native
    # and safe-control-gym gates); a length: a square stand 2 * support_radius wide and this
    # long, fixed to the frame under its bottom bar (lsy_drone_racing's gate_stand box)
    stand_length: float | None = None


PREDEFINED_GATE_TYPES: dict[str, GateType] = {
    "tall": GateType(1.0, 0.40, 0.05, 0.05, 0.05),
    "low": GateType(0.525, 0.40, 0.05, 0.05, 0.05),
}


@dataclass(frozen=True)
class Gate:
    """A square gate frame on a stand; flight through it goes along `normal`.

    `roll` and `pitch` tilt it about its normal and its bars' axis (lsy_drone_racing's rpy,
    rotation Rz(yaw) Ry(pitch) Rx(roll) of a body whose x is the normal); nominal gates stand
    upright, a true gate drawn from bounds with a roll or pitch term is tilted."""

    id: int
    center: Vec3
    yaw: float
    type_name: str
    kind: GateType
    one_way: bool = False
    roll: float = 0.0
    pitch: float = 0.0

    @property
    def upright(self) -> bool:
        return self.roll == 0.0 and self.pitch == 0.0

    @property
    def normal(self) -> np.ndarray:
        """The direction of flight through the gate (`collision.gates.gate_frame`'s n)."""
        return self.frame[1]

    @property
    def u(self) -> np.ndarray:
        """In-plane horizontal axis (left/right bars lie at -/+ u)."""
        return self.frame[0]

    @property
    def frame(self) -> np.ndarray:
        """Rows u, n, w: the gate frame used by the contract's part table."""
        return gate_rotation(self.yaw, self.roll, self.pitch)


@dataclass(frozen=True)
class Obstacle:
    """A vertical pole standing on the ground."""

    pos: tuple[float, float]
    radius: float = 0.05
    height: float = 1.05


@dataclass(frozen=True)
class Margins:
    """How much the parts grow in a collision world.

    Every part grows by `safety` plus its uncertainty: the cover of its object's pose bounds
    (`collision.gates.gate_parts`, `pole_part`: the most any point of the part can move over
    the bounds) when `cover` is set, and at least `gate_uncertainty` / `obstacle_uncertainty`.
    The nominal world (`Track.nominal()`) keeps `safety` alone."""

    safety: float = 0.10
    obstacle_uncertainty: float = 0.0
    gate_uncertainty: float = 0.0
    cover: bool = True

    @property
    def gate_inflation(self) -> float:
        return gate_inflation(self)

    @property
    def obstacle_inflation(self) -> float:
        return self.safety + self.obstacle_uncertainty


DEFAULT_SENSOR_RANGE = 0.7  # m: lsy_drone_racing's env.sensor_range, used when a file gives none


@dataclass(frozen=True)
class PoseBounds:
    """Uniform bounds on an object's true pose around its nominal one: offsets on x, y, z (m),
    yaw, roll and pitch (rad), each drawn independently from [low, high]. All zero: the pose
    is exact. Four values (x, y, z, yaw) are padded with exact roll and pitch."""

    low: tuple[float, ...] = (0.0,) * 6
    high: tuple[float, ...] = (0.0,) * 6

    def __post_init__(self) -> None:
        for side in ("low", "high"):
            v = tuple(float(x) for x in getattr(self, side))
            object.__setattr__(self, side, (v + (0.0,) * 6)[:6])

    @classmethod
    def symmetric(
        cls,
        x: float = 0.0,
        y: float = 0.0,
        z: float = 0.0,
        yaw: float = 0.0,
        roll: float = 0.0,
        pitch: float = 0.0,
    ) -> PoseBounds:
        v = (x, y, z, yaw, roll, pitch)
        return cls(tuple(-a for a in v), v)

    def largest(self, axis: int) -> float:
        """max(|low|, |high|) on one axis (0-2 x, y, z; 3 yaw; 4 roll; 5 pitch)."""
        return max(abs(self.low[axis]), abs(self.high[axis]))

    @property
    def tilted(self) -> bool:
        """Does the object's true pose tilt (a roll or pitch term)?"""
        return self.largest(4) > 0 or self.largest(5) > 0

    @property
    def exact(self) -> bool:
        return not any(self.low) and not any(self.high)

    def position_bound(self, axes: int = 3) -> float:
        """The largest |offset| over the first `axes` position axes: the inflation it needs."""
        return max(abs(v) for v in (*self.low[:axes], *self.high[:axes]))


EXACT = PoseBounds()

Range3 = tuple[tuple[float, float, float], tuple[float, float, float]]
ZERO3: Range3 = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))


@dataclass(frozen=True)
class VehicleBounds:
    """The vehicle's declared randomizations and disturbances (a peer file's), drawn per trial.

    `mass` (kg) and `inertia` (kg m^2, diagonal) are uniform offsets on the model's values;
    `action_noise` the standard deviation of normal noise added to every command each control
    step, on the full-state setpoint (lsy_drone_racing's "state" actions: m, m/s, m/s^2, rad)
    or on each rotor's thrust (safe-control-gym's thrust inputs, N) as `action_noise_on` says;
    `force` (N) and `torque` (N m) uniform bounds of a disturbance applied at the centre of
    mass in the world frame, drawn each control step (safe-control-gym) or each physics step
    (lsy_drone_racing's simulator) as `disturb_every` says."""

    mass: tuple[float, float] = (0.0, 0.0)
    inertia: Range3 = ZERO3
    action_noise: float = 0.0
    action_noise_on: str = "setpoint"  # "setpoint" | "thrust"
    force: Range3 = ZERO3
    torque: Range3 = ZERO3
    disturb_every: str = "control"  # "control" | "physics"

    @property
    def exact(self) -> bool:
        return (
            self.mass == (0.0, 0.0)
            and self.inertia == ZERO3
            and self.action_noise == 0.0
            and self.force == ZERO3
            and self.torque == ZERO3
        )


@dataclass(frozen=True)
class FlightConditions:
    """One trial's drawn vehicle: what the simulator flies (`VehicleBounds` drawn). The start
    pose's offsets are in the true track's start; its roll and pitch are here."""

    mass_offset: float = 0.0
    inertia_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    start_roll: float = 0.0
    start_pitch: float = 0.0
    action_noise: float = 0.0
    action_noise_on: str = "setpoint"
    force: Range3 = ZERO3
    torque: Range3 = ZERO3
    disturb_every: str = "control"
    noise_seed: int = 0  # the per-step noise and disturbance generator's seed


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
    start: PoseBounds = EXACT  # the drone's start: x, y, z, yaw, roll, pitch offsets
    vehicle: VehicleBounds = field(default_factory=VehicleBounds)
    per_trial: bool = True  # False (safe-control-gym's reseed_on_reset): every trial is trial 0

    def gate(self, index: int) -> PoseBounds:
        return self.gates[index] if index < len(self.gates) else EXACT

    def obstacle(self, index: int) -> PoseBounds:
        return self.obstacles[index] if index < len(self.obstacles) else EXACT

    @property
    def exact(self) -> bool:
        """Nothing is drawn: every object, the start and the vehicle are exact."""
        return self.exact_objects and self.start.exact and self.vehicle.exact

    @property
    def exact_objects(self) -> bool:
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
    warnings: tuple[str, ...] = ()  # `file: key: message` lines: declared, not modelled
    conditions: FlightConditions | None = None  # a true track's drawn vehicle (None: nominal)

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

        return replace(self, margins=Margins(self.margins.safety, cover=False))

    @property
    def takeoff_point(self) -> np.ndarray:
        """First planned point: `takeoff_height` above the start (default: first gate's height)."""
        x, y, z = self.start_pos
        if self.takeoff_height is not None:
            return np.array([x, y, z + self.takeoff_height])
        return np.array([x, y, self.gate(self.order[0]).center[2]])
