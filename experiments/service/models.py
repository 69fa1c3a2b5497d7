"""The request bodies, as pydantic models (unknown keys refused, types and ranges checked).

Field names and defaults are those of `gateplan plan` / `fly` (experiments.commands.plan,
planners.trajectory); the server's configurable caps (iterations, time limit) are checked
by the app, not here, so an operator can change them.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field

MAX_TEXT = 1024 * 1024

Scalar = int | float | bool | str


class TrackRef(BaseModel):
    """A track: its file text (format optional: sniffed as the CLI does) or a shipped name."""

    model_config = ConfigDict(extra="forbid")

    track: str | None = Field(None, max_length=MAX_TEXT, description="track file text")
    track_name: str | None = Field(None, max_length=64, description="a shipped track's name",
                                   examples=["forest"])
    format: Literal["native", "scg", "lsy"] | None = None
    filename: str | None = Field(None, max_length=128,
                                 description="the uploaded file's name (names the track in "
                                             "messages; no path is ever opened)")
    approach: float = Field(0.3, gt=0, le=2.0, description="approach point distance (m)")


class PlanRequest(TrackRef):
    planner: str = Field("biased-rrtstar", max_length=64)
    params: dict[str, Scalar] = Field(default_factory=dict,
                                      description="planner parameters (GET /api/planners)")
    seed: int = Field(0, ge=0, le=2**31 - 1)
    iterations: int | None = Field(None, ge=1, description="iteration budget per leg "
                                   "(default 2000 when no time_limit)")
    time_limit: float | None = Field(None, gt=0, description="seconds per leg")
    simplify: bool = False
    dims: Literal[2, 3] = 3


class TrajectoryRequest(PlanRequest):
    v_max: float = Field(4.0, gt=0, le=20.0, description="m/s")
    a_max: float = Field(8.0, gt=0, le=100.0, description="m/s^2")
    rate: float = Field(50.0, gt=0, le=1000.0, description="samples per second")


class BenchJob(BaseModel):
    model_config = ConfigDict(extra="forbid")

    kind: Literal["bench"]
    config: str = Field(..., max_length=256 * 1024,
                        description="sweep config TOML as `gateplan bench` reads; "
                                    "bench.tracks are shipped names or keys of `tracks`")
    tracks: dict[str, Annotated[str, Field(max_length=MAX_TEXT)]] = Field(
        default_factory=dict, description="uploaded track texts by file name")


class RaceJob(PlanRequest):
    kind: Literal["race"]
    flight: dict[str, Scalar] = Field(default_factory=dict,
                                      description="flight settings (v_max, a_max, ...)")


JobRequest = Annotated[BenchJob | RaceJob, Field(discriminator="kind")]
