"""The flight stage's settings: the trajectory limits plus the simulation's (the `[flight]` table).

Beside the flight code it configures; light to import (no simulator is loaded), so config files,
the service and the command line validate a flight without PyBullet or crazyflow.
"""

from __future__ import annotations

import os
import sys
from typing import Any, Literal

from pydantic import Field, ValidationInfo, field_validator, model_validator

from planners.errors import InputError
from planners.motion.settings import TrajectorySettings

__all__ = ["FlightSettings", "Simulator", "CRAZYFLOW_HINT", "PEER_RATES", "crazyflow_available"]


Simulator = Literal["pybullet", "crazyflow"]
CRAZYFLOW_HINT = "pip install 'gateplan[crazyflow]'"


def crazyflow_available() -> bool:
    """Is crazyflow installed? (Found, not imported: importing it sets SCIPY_ARRAY_API, which
    must never happen in the user's process; it flies in a child process.)"""
    import importlib.util

    return importlib.util.find_spec("crazyflow") is not None


# crazyflow flies lsy_drone_racing's conditions: its rates unless the user gives others, and
# the acceleration lead its slower attitude loop needs (experiments.flight.crazyflow_flight)
# (and no ground effect: its model has none, so a settings dump reads back as it was)
PEER_RATES = {
    "ctrl_freq": 50,
    "pyb_freq": 500,
    "acc_preview": 0.14,
    "acc_window": 0.14,
    "ground_effect": False,
}
PYBULLET_ONLY = ("drag", "ground_effect", "gui", "video")  # flight keys crazyflow cannot fly


class FlightSettings(TrajectorySettings):
    """The trajectory limits plus the flight's settings (the `[flight]` table).

    `sim` is the simulator that flies: "pybullet" (ours: 240 Hz physics, 48 Hz setpoints) or
    "crazyflow" (lsy_drone_racing's, an optional extra: 500 Hz physics and 50 Hz state
    commands by default, `experiments.flight.crazyflow_flight`).
    """

    sim: Simulator = Field(
        "pybullet",
        description="simulator: pybullet, or crazyflow (pip install 'gateplan[crazyflow]')",
    )
    ctrl_freq: int = Field(48, ge=10, le=2000, description="control (setpoint) rate, Hz")
    pyb_freq: int = Field(240, ge=240, le=2000, description="physics rate, Hz")
    takeoff_duration: float = Field(2.0, ge=0.1, le=60, description="s")
    hover_s: float = Field(
        0.0,
        ge=0,
        le=60,
        description="s of hover at the takeoff point before the track (--hover; a separate "
        "takeoff then comes first)",
    )
    from_ground: bool = Field(
        True,
        description="the race on lsy's clock: the trajectory starts at rest on the ground (the "
        "takeoff part of it) and runs on past the last gate before it stops; false (with "
        "--hover S): a separate takeoff and hover first, a stop at the last gate's exit point",
    )
    hold_s: float = Field(0.5, ge=0, le=60, description="s")
    land_height: float = Field(0.03, ge=0, le=1, description="m")
    land_duration: float = Field(2.0, ge=0.1, le=60, description="s")
    off_s: float = Field(0.5, ge=0, le=60, description="s")
    acc_preview: float = Field(
        0.08, ge=0, le=1, description="s: acceleration feed-forward taken this far ahead"
    )
    acc_window: float = Field(
        0.0,
        ge=0,
        le=1,
        description="s: the feed-forward averaged over this window around the preview (0: none)",
    )
    drag: bool = True
    ground_effect: bool = True
    gui: bool = False
    video: str | None = Field(None, max_length=4096, description=".gif or .mp4 to save")
    video_fps: int = Field(15, ge=1, le=120)
    video_width: int = Field(480, ge=16, le=4096)
    video_height: int = Field(360, ge=16, le=4096)
    video_camera: Literal["chase", "overview"] = "chase"
    latency: str | float = Field(
        "measured",
        description=(
            "how long a replan takes in the flight: measured (its real wall time) or SECONDS "
            "(every replan takes exactly that long in simulated time: the same flight on any "
            "machine)"
        ),
    )

    @field_validator("latency", mode="before")
    @classmethod
    def _latency(cls, v):
        if v == "measured":
            return v
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 < v <= 10:
            raise ValueError("expected 'measured' or seconds within (0, 10]")
        return float(v)

    @model_validator(mode="before")
    @classmethod
    def _peer_rates(cls, data: Any) -> Any:
        if isinstance(data, dict) and data.get("sim") == "crazyflow":
            # from the ground, crazyflow's state controller lags the climb by 0.2-0.3 m and
            # loses the default track after gate 1 (measured): its separate takeoff stays
            return {**PEER_RATES, "from_ground": False, **data}
        return data

    @field_validator(*PYBULLET_ONLY)
    @classmethod
    def _pybullet_only(cls, v: Any, info: ValidationInfo) -> Any:
        """What crazyflow cannot fly is refused when the settings are read, not in flight."""
        if info.data.get("sim") != "crazyflow":
            return v
        why = {
            "drag": (v is False, "crazyflow always flies its drone model's own drag"),
            "ground_effect": (v is True, "crazyflow's drone model has no ground effect"),
            "gui": (v is True, "crazyflow flies headless"),
            "video": (v is not None, "crazyflow renders no frames"),
        }[info.field_name]
        if why[0]:
            raise ValueError(f"PyBullet's only with sim = 'crazyflow' ({why[1]})")
        return v

    @model_validator(mode="before")
    @classmethod
    def _hover_in_air(cls, data: Any) -> Any:
        """A hover (`--hover S`) is at the takeoff point: the trajectory starts there."""
        if isinstance(data, dict) and "from_ground" not in data:
            hover = data.get("hover_s", 0)
            if isinstance(hover, (int, float)) and not isinstance(hover, bool) and hover > 0:
                return {**data, "from_ground": False}
        return data

    @model_validator(mode="after")
    def _rates(self) -> FlightSettings:
        if self.hover_s > 0 and self.from_ground:
            raise ValueError(
                "hover_s: a hover is at the takeoff point in the air; it needs from_ground = false"
            )
        if self.ctrl_freq > self.pyb_freq:
            raise ValueError(
                f"ctrl_freq ({self.ctrl_freq}) must not exceed pyb_freq ({self.pyb_freq})"
            )
        if self.pyb_freq % self.ctrl_freq:
            raise ValueError(
                f"pyb_freq ({self.pyb_freq}) must be a multiple of ctrl_freq ({self.ctrl_freq})"
            )
        return self

    def check(self) -> None:
        """What depends on this machine, not on the values: a display, the video's folder,
        the crazyflow extra."""
        if self.sim == "crazyflow" and not crazyflow_available():
            raise InputError(f"--sim crazyflow: crazyflow is not installed; {CRAZYFLOW_HINT}")
        if self.gui and sys.platform.startswith("linux") and not os.environ.get("DISPLAY"):
            # PyBullet's GUI exits the whole process when there is no X server
            raise InputError(
                "--gui: no display (DISPLAY is not set); fly headless and use --video FILE instead"
            )
        if self.video:
            from experiments.flight.video import check_video_path

            check_video_path(self.video)
