"""The PyBullet world: the track's real parts as static bodies, a ground slab, and the drone.

Gates and poles come from `collision.parts.track_parts(track, inflated=False)`, the same
geometry every other consumer reads, so a contact here is a contact with the shape the planner
inflated. The drone is the project's URDF; each physics step the simulator applies every rotor's
thrust kf·ω² at that rotor's position and the rotors' summed yaw torque km·ω² about the body z
axis (both given in the world frame, on the base), plus optional drag and ground effect in the
form gym-pybullet-drones uses (drag ∝ Σω · v per body axis; ground effect adds
kf·ω²·k_ge·(r_prop / 4h)² per rotor at height h, h clipped below).

A true track's drawn `FlightConditions` are flown as the peers do: the body's mass and inertia
are set on the PyBullet body (`changeDynamics`), the drone starts at the drawn pose (roll and
pitch included), and a force / torque disturbance (`disturb`) and rotor-thrust noise
(`thrust_noise`) are applied at every physics step of the control step they were drawn for.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from collision.parts import BoxPart, track_parts
from collision.track import Track
from experiments.flight.model import GRAVITY, QuadParams, urdf_path
from experiments.quiet import quiet_output


def _import_pybullet():
    """PyBullet prints its build time on import (C stdio); keep command output clean."""
    if "pybullet" in sys.modules:
        return sys.modules["pybullet"]
    with quiet_output():
        import pybullet
    return pybullet


p = _import_pybullet()
GROUND = "ground"
_RPM_TO_RAD_S = 2 * math.pi / 60


@dataclass(frozen=True)
class DroneState:
    pos: np.ndarray
    quat: np.ndarray  # x, y, z, w
    rot: np.ndarray  # body -> world
    vel: np.ndarray  # world frame
    omega: np.ndarray  # body frame


class Simulator:
    """One PyBullet client holding one track and one drone."""

    def __init__(
        self,
        track: Track,
        params: QuadParams,
        pyb_freq: int,
        *,
        gui: bool = False,
        drag: bool = True,
        ground_effect: bool = True,
    ) -> None:
        self.params = params
        self.dt = 1.0 / pyb_freq
        self.drag = drag
        self.ground_effect = ground_effect
        self.client = p.connect(p.GUI if gui else p.DIRECT)
        if self.client < 0:
            from planners.errors import InputError

            raise InputError(
                "--gui: cannot open a PyBullet window (no display?); "
                "fly headless and use --video FILE instead"
            )
        cid = self.client
        p.resetSimulation(physicsClientId=cid)
        p.setGravity(0, 0, -GRAVITY, physicsClientId=cid)
        p.setTimeStep(self.dt, physicsClientId=cid)
        if gui:
            p.configureDebugVisualizer(p.COV_ENABLE_GUI, 0, physicsClientId=cid)
        self.names: dict[int, str] = {}
        self._add_ground(track)
        for part in track_parts(track, inflated=False):
            self._add_part(part)
        x, y, z = track.start_pos
        orn = p.getQuaternionFromEuler([0.0, 0.0, track.start_yaw])
        self.drone = p.loadURDF(
            urdf_path(), [x, y, z], orn, flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=cid
        )
        p.changeDynamics(self.drone, -1, linearDamping=0.0, angularDamping=0.0, physicsClientId=cid)
        cond = track.conditions
        self.force = np.zeros(3)
        self.torque = np.zeros(3)
        self.thrust_noise = np.zeros(4)
        self.redraw = None  # a per-physics-step draw of (force, torque), when set
        if cond is not None:
            orn = p.getQuaternionFromEuler([cond.start_roll, cond.start_pitch, track.start_yaw])
            p.resetBasePositionAndOrientation(self.drone, [x, y, z], orn, physicsClientId=cid)
            mass = params.mass + cond.mass_offset
            inertia = np.asarray(params.inertia) + np.asarray(cond.inertia_offset)
            if mass <= 0 or np.any(inertia <= 0):
                from planners.errors import InputError

                raise InputError(
                    f"{track.source or track.name}: the drawn mass {mass:g} kg or inertia "
                    f"{inertia.tolist()} is not positive (the randomization bounds are too wide)"
                )
            p.changeDynamics(
                self.drone,
                -1,
                mass=float(mass),
                localInertiaDiagonal=inertia.tolist(),
                physicsClientId=cid,
            )
        self.rotors = params.rotor_positions
        self.yaw_signs = params.yaw_signs
        # height below which the ground-effect formula is held constant (gym-pybullet-drones)
        self.ge_clip = (
            0.25
            * params.prop_radius
            * math.sqrt(
                15 * params.max_rpm**2 * params.kf * params.gnd_eff_coeff / params.max_thrust
            )
        )

    # ---- bodies -------------------------------------------------------------------------------
    def _add_ground(self, track: Track) -> None:
        lo, hi = np.asarray(track.arena.low), np.asarray(track.arena.high)
        half = [0.5 * (hi[0] - lo[0]) + 2.0, 0.5 * (hi[1] - lo[1]) + 2.0, 0.05]
        centre = [0.5 * (hi[0] + lo[0]), 0.5 * (hi[1] + lo[1]), -0.05]
        self._add_body(
            GROUND, p.GEOM_BOX, centre, [0, 0, 0, 1], [0.75, 0.78, 0.72, 1], halfExtents=half
        )

    def _add_part(self, part) -> None:
        if isinstance(part, BoxPart):
            axes = np.array(part.axes, dtype=float)
            if np.linalg.det(axes) < 0:  # the gate frame (u, n, w) is left-handed; a box is
                axes[0] = -axes[0]  # symmetric, so flipping one axis gives the same shape
            quat = Rotation.from_matrix(axes.T).as_quat()
            colour = [0.9, 0.45, 0.1, 1] if "gate" in part.name else [0.4, 0.4, 0.4, 1]
            self._add_body(
                part.name, p.GEOM_BOX, part.center, quat, colour, halfExtents=list(part.half)
            )
        else:
            h = part.z_high - part.z_low
            centre = [part.xy[0], part.xy[1], 0.5 * (part.z_low + part.z_high)]
            colour = [0.5, 0.5, 0.55, 1] if "gate" in part.name else [0.2, 0.3, 0.8, 1]
            self._add_body(
                part.name,
                p.GEOM_CYLINDER,
                centre,
                [0, 0, 0, 1],
                colour,
                radius=part.radius,
                height=h,
                length=h,
            )

    def _add_body(self, name, geom, pos, quat, colour, **size) -> None:
        cid = self.client
        col_args = {k: v for k, v in size.items() if k != "length"}
        vis_args = {k: v for k, v in size.items() if k != "height"}
        col = p.createCollisionShape(geom, physicsClientId=cid, **col_args)
        vis = p.createVisualShape(geom, rgbaColor=colour, physicsClientId=cid, **vis_args)
        body = p.createMultiBody(0.0, col, vis, list(pos), list(quat), physicsClientId=cid)
        self.names[body] = name

    # ---- drone --------------------------------------------------------------------------------
    def state(self) -> DroneState:
        cid = self.client
        pos, quat = p.getBasePositionAndOrientation(self.drone, physicsClientId=cid)
        vel, omega = p.getBaseVelocity(self.drone, physicsClientId=cid)
        rot = np.array(p.getMatrixFromQuaternion(quat)).reshape(3, 3)
        return DroneState(
            np.array(pos), np.array(quat), rot, np.array(vel), rot.T @ np.array(omega)
        )

    def body_dynamics(self) -> tuple[float, np.ndarray]:
        """(mass, inertia diagonal) of the PyBullet body: what the physics flies."""
        info = p.getDynamicsInfo(self.drone, -1, physicsClientId=self.client)
        return float(info[0]), np.array(info[2], dtype=float)

    def disturb(
        self, force: np.ndarray, torque: np.ndarray, thrust_noise: np.ndarray, redraw=None
    ) -> None:
        """The disturbance applied at every following physics step (until the next call);
        `redraw` (a callable giving (force, torque)) draws them afresh at every physics step."""
        self.force = np.asarray(force, dtype=float)
        self.torque = np.asarray(torque, dtype=float)
        self.thrust_noise = np.asarray(thrust_noise, dtype=float)
        self.redraw = redraw

    def step(self, rpm: np.ndarray, state: DroneState) -> None:
        """Apply the rotors' forces and torque for one physics step, then step."""
        cid, prm = self.client, self.params
        thrust = prm.kf * rpm**2
        if rpm.any():  # noise on the commanded thrusts, never on stopped motors
            thrust = np.maximum(thrust + self.thrust_noise, 0.0)
        if self.ground_effect:
            heights = state.pos[2] + (state.rot @ self.rotors.T)[2]
            h = np.maximum(heights, self.ge_clip)
            thrust = thrust * (1.0 + prm.gnd_eff_coeff * (prm.prop_radius / (4 * h)) ** 2)
        z_axis = state.rot[:, 2]
        where = state.pos + self.rotors @ state.rot.T
        forces = thrust[:, None] * z_axis[None, :]
        for i in range(4):
            p.applyExternalForce(
                self.drone,
                -1,
                forces[i].tolist(),
                where[i].tolist(),
                p.WORLD_FRAME,
                physicsClientId=cid,
            )
        yaw_torque = float(np.dot(self.yaw_signs, prm.km * rpm**2))
        p.applyExternalTorque(
            self.drone, -1, (yaw_torque * z_axis).tolist(), p.WORLD_FRAME, physicsClientId=cid
        )
        if self.drag:
            spin = float(np.sum(rpm)) * _RPM_TO_RAD_S
            v_body = state.rot.T @ state.vel
            f_body = -spin * np.array([prm.drag_xy, prm.drag_xy, prm.drag_z]) * v_body
            p.applyExternalForce(
                self.drone,
                -1,
                (state.rot @ f_body).tolist(),
                state.pos.tolist(),
                p.WORLD_FRAME,
                physicsClientId=cid,
            )
        if self.redraw is not None:
            self.force, self.torque = self.redraw()
        if self.force.any():
            p.applyExternalForce(
                self.drone,
                -1,
                self.force.tolist(),
                state.pos.tolist(),
                p.WORLD_FRAME,
                physicsClientId=cid,
            )
        if self.torque.any():
            p.applyExternalTorque(
                self.drone, -1, self.torque.tolist(), p.WORLD_FRAME, physicsClientId=cid
            )
        p.stepSimulation(physicsClientId=cid)

    def contacts(self) -> set[str]:
        """Names of the bodies the drone touches after the last step (penetration <= 0)."""
        pts = p.getContactPoints(bodyA=self.drone, physicsClientId=self.client)
        return {self.names.get(c[2], f"body {c[2]}") for c in pts if c[8] <= 0.0}

    def render(
        self,
        width: int,
        height: int,
        target: np.ndarray,
        distance: float,
        yaw_deg: float,
        pitch_deg: float,
    ) -> np.ndarray:
        """One RGB frame from TinyRenderer (works headless)."""
        cid = self.client
        view = p.computeViewMatrixFromYawPitchRoll(
            list(target), distance, yaw_deg, pitch_deg, 0.0, 2, physicsClientId=cid
        )
        proj = p.computeProjectionMatrixFOV(55.0, width / height, 0.05, 50.0, physicsClientId=cid)
        _, _, rgba, _, _ = p.getCameraImage(
            width, height, view, proj, renderer=p.ER_TINY_RENDERER, physicsClientId=cid
        )
        return np.reshape(np.asarray(rgba, dtype=np.uint8), (height, width, 4))[:, :, :3]

    def close(self) -> None:
        if p.isConnected(self.client):
            p.disconnect(self.client)
