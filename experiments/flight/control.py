"""Full-state setpoint tracking: a position loop and geometric attitude control on SO(3).

Lee, Leok & McClamroch, "Geometric tracking control of a quadrotor UAV on SE(3)" (CDC 2010):
the position loop turns position/velocity errors plus the acceleration feed-forward into a
desired thrust vector F = -Kp e_p - Kv e_v - Ki ∫e_p + m g e3 + m a_d; its direction and the
setpoint yaw give the desired attitude R_d; the attitude loop applies
M = -K_R e_R - K_Ω e_Ω + Ω × JΩ with e_R = ½ vee(R_dᵀR - RᵀR_d). The position loop runs at the
control rate (the setpoint rate, `ctrl_freq`); the attitude loop runs at every physics step, as
the Crazyflie's on-board attitude controller runs faster than the setpoints arrive.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from experiments.flight.model import GRAVITY, Mixer, QuadParams

MAX_TILT = math.radians(60.0)  # the position loop never asks for more lean than this


@dataclass(frozen=True)
class Gains:
    """Natural frequencies (rad/s) and damping ratios; scaled by mass and inertia below."""

    pos_xy: float = 6.0
    pos_z: float = 7.0
    pos_damping: float = 0.95
    pos_integral: float = 1.0  # 1/s, times Kp
    att_rp: float = 30.0
    att_yaw: float = 8.0
    att_damping: float = 0.9


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """3-vector cross product (np.cross costs ~20x more on single vectors)."""
    a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
    b0, b1, b2 = float(b[0]), float(b[1]), float(b[2])
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def _vee(m: np.ndarray) -> np.ndarray:
    return np.array([m[2, 1], m[0, 2], m[1, 0]])


class GeometricController:
    def __init__(self, params: QuadParams, gains: Gains = Gains()) -> None:  # noqa: B008
        self.params = params
        self.mixer = Mixer(params)
        m, J = params.mass, params.inertia
        w = np.array([gains.pos_xy, gains.pos_xy, gains.pos_z])
        self.kp = m * w**2
        self.kv = m * 2 * gains.pos_damping * w
        self.ki = self.kp * gains.pos_integral
        wa = np.array([gains.att_rp, gains.att_rp, gains.att_yaw])
        self.kr = J * wa**2
        self.kw = J * 2 * gains.att_damping * wa
        self.integral = np.zeros(3)
        self.force = np.array([0.0, 0.0, params.weight])
        self.yaw = 0.0

    def reset(self) -> None:
        self.integral[:] = 0.0

    def position_update(
        self,
        pos: np.ndarray,
        vel: np.ndarray,
        ref_pos: np.ndarray,
        ref_vel: np.ndarray,
        ref_acc: np.ndarray,
        ref_yaw: float,
        dt: float,
        integrate: bool = True,
    ) -> np.ndarray:
        """New desired thrust vector (world frame) from a full-state setpoint."""
        p = self.params
        e_p = pos - ref_pos
        e_v = vel - ref_vel
        if integrate:
            self.integral = np.clip(self.integral + e_p * dt, -0.3, 0.3)
        f = -self.kp * e_p - self.kv * e_v - self.ki * self.integral
        f = f + p.mass * (ref_acc + np.array([0.0, 0.0, GRAVITY]))
        # lean and thrust limits: keep some authority for attitude
        f[2] = max(f[2], 0.2 * p.weight)
        horiz = math.hypot(f[0], f[1])
        max_h = f[2] * math.tan(MAX_TILT)
        if horiz > max_h:
            f[:2] *= max_h / horiz
        norm = float(np.linalg.norm(f))
        cap = 0.95 * p.max_thrust
        if norm > cap:
            f *= cap / norm
        self.force = f
        self.yaw = ref_yaw
        return f

    def attitude_update(self, rot: np.ndarray, omega_body: np.ndarray) -> tuple[np.ndarray, bool]:
        """Rotor speeds (rpm) for the current desired thrust vector; and whether they saturated."""
        f = self.force
        b3 = f / math.sqrt(float(f @ f))
        b1c = np.array([math.cos(self.yaw), math.sin(self.yaw), 0.0])
        b2 = _cross(b3, b1c)
        b2 /= math.sqrt(float(b2 @ b2))
        b1 = _cross(b2, b3)
        rd = np.array([b1, b2, b3]).T
        e_r = 0.5 * _vee(rd.T @ rot - rot.T @ rd)
        J = self.params.inertia
        moments = -self.kr * e_r - self.kw * omega_body + _cross(omega_body, J * omega_body)
        thrust = max(float(f @ rot[:, 2]), 0.0)
        rpm, saturated = self.mixer.rotor_rpm(thrust, moments)
        if saturated:  # give up yaw first: it is the weakest axis and the least urgent
            rpm2, saturated = self.mixer.rotor_rpm(thrust, np.array([moments[0], moments[1], 0.0]))
            rpm = rpm2
        return rpm, saturated
