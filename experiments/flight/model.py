"""The quadrotor's parameters, read from the project's URDF, and the rotor mixing.

Rotor speeds are in rpm (the unit of cf2x's kf and km): thrust kf·ω², yaw torque km·ω². Rotors
sit at (±arm/√2, ±arm/√2) in the X configuration, numbered as cf2x: 0 front-right, 1 back-right,
2 back-left, 3 front-left, with yaw-torque signs (-, +, -, +).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from importlib import resources

import numpy as np

GRAVITY = 9.81
URDF_NAME = "cf2x.urdf"


def urdf_path() -> str:
    return str(resources.files("experiments.flight").joinpath(URDF_NAME))


@dataclass(frozen=True)
class QuadParams:
    mass: float
    inertia: np.ndarray  # (3,) diagonal, kg m^2
    arm: float
    kf: float
    km: float
    thrust2weight: float
    gnd_eff_coeff: float
    prop_radius: float
    drag_xy: float
    drag_z: float
    collision_radius: float
    collision_height: float

    @property
    def weight(self) -> float:
        return self.mass * GRAVITY

    @property
    def max_thrust(self) -> float:
        """Total thrust with every rotor at full speed."""
        return self.thrust2weight * self.weight

    @property
    def max_rpm(self) -> float:
        return math.sqrt(self.max_thrust / (4 * self.kf))

    @property
    def hover_rpm(self) -> float:
        return math.sqrt(self.weight / (4 * self.kf))

    @property
    def rotor_positions(self) -> np.ndarray:
        """(4, 3) rotor centres in the body frame."""
        a = self.arm / math.sqrt(2)
        return np.array([[a, -a, 0.0], [-a, -a, 0.0], [-a, a, 0.0], [a, a, 0.0]])

    @property
    def yaw_signs(self) -> np.ndarray:
        return np.array([-1.0, 1.0, -1.0, 1.0])

    @property
    def mixer(self) -> np.ndarray:
        """(4, 4) A with [F, Mx, My, Mz] = A @ rotor thrusts."""
        r = self.rotor_positions
        return np.array([np.ones(4), r[:, 1], -r[:, 0], self.yaw_signs * self.km / self.kf])


def load_params(path: str | None = None) -> QuadParams:
    """Parameters from the URDF: mass and inertia from <inertial>, the rest from <properties>."""
    root = ET.parse(path or urdf_path()).getroot()
    props = {k: float(v) for k, v in root.find("properties").attrib.items()}
    inertial = root.find("link/inertial")
    mass = float(inertial.find("mass").attrib["value"])
    ia = inertial.find("inertia").attrib
    return QuadParams(
        mass=mass,
        inertia=np.array([float(ia["ixx"]), float(ia["iyy"]), float(ia["izz"])]),
        arm=props["arm"],
        kf=props["kf"],
        km=props["km"],
        thrust2weight=props["thrust2weight"],
        gnd_eff_coeff=props["gnd_eff_coeff"],
        prop_radius=props["prop_radius"],
        drag_xy=props["drag_coeff_xy"],
        drag_z=props["drag_coeff_z"],
        collision_radius=props["collision_radius"],
        collision_height=props["collision_height"],
    )


class Mixer:
    """Collective thrust and body moments -> rotor speeds, clipped to the motor range."""

    def __init__(self, params: QuadParams) -> None:
        self.params = params
        self.inverse = np.linalg.inv(params.mixer)
        self.max_rotor_thrust = params.max_thrust / 4

    def rotor_rpm(self, thrust: float, moments: np.ndarray) -> tuple[np.ndarray, bool]:
        """(rpm (4,), saturated): rotor speeds for the wrench, and whether any was clipped."""
        f = self.inverse @ np.array([thrust, moments[0], moments[1], moments[2]])
        saturated = bool(f.min() < 0.0 or f.max() > self.max_rotor_thrust)
        clipped = np.minimum(np.maximum(f, 0.0), self.max_rotor_thrust)
        return np.sqrt(clipped / self.params.kf), saturated
