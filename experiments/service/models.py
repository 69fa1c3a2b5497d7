"""The request bodies: the settings layer's models (`planners.settings`, `experiments.settings`)
plus where the track comes from. Nothing here restates a setting's type, default or bound; the
server's own caps (iterations, time limit per leg) are checked by the app, so an operator can
change them.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from experiments.flight.settings import FlightSettings
from experiments.settings import MAX_TRIALS, Uncertainty
from planners.motion.settings import TrajectorySettings
from planners.settings import Approach, PlanSettings, Settings

# characters of one track text: real tracks are 1-4 kB, and parsing is linear in the size
# (256 KiB of [[gates]] took 0.3-0.8 s on a shared 2-core machine; 64 KiB stays well under the
# 1 s a hostile track may cost)
MAX_TEXT = 64 * 1024
MAX_UPLOADS = 32  # uploaded tracks in one job
UploadName = Annotated[
    str, Field(min_length=1, max_length=128, pattern=r"^[A-Za-z0-9][A-Za-z0-9._-]*$")
]


class TrackRef(Settings):
    """A track: its file text (format optional: from `filename`'s suffix or sniffed, as the CLI
    does) or a shipped track's name. A request never names a file on the server."""

    track: str | None = Field(
        None, max_length=MAX_TEXT, description="track file text (at most 64 KiB)"
    )
    track_name: str | None = Field(
        None,
        max_length=64,
        description="a shipped track's name (GET /api/tracks)",
        examples=["forest"],
    )
    format: Literal["native", "scg", "lsy"] | None = None
    filename: str | None = Field(
        None,
        max_length=128,
        description="the uploaded file's name (names the track in "
        "messages; no path is ever opened)",
    )

    @model_validator(mode="after")
    def _one_track(self):
        if (self.track is None) == (self.track_name is None):
            raise ValueError("track: give exactly one of track (file text) and track_name")
        return self


class ValidateRequest(TrackRef):
    approach: Approach = PlanSettings().approach


class PlanRequest(TrackRef, PlanSettings):
    """A track plus `PlanSettings` (planner, params, seed, iterations, time_limit, ...)."""


class TrajectoryRequest(PlanRequest, TrajectorySettings):
    """A plan request plus `TrajectorySettings` (v_max, a_max, ...) and the sampling rate."""

    rate: float = Field(
        50.0,
        ge=1.0,
        le=1000.0,
        description="samples per second (an answer holds at most 100000 samples)",
    )


class RemoteFlight(FlightSettings):
    """`FlightSettings` as a request may give them: no window, no video file on the server."""

    @model_validator(mode="after")
    def _headless(self) -> RemoteFlight:
        if self.gui or self.video:
            raise ValueError("gui and video cannot be requested from the service")
        return self


class BenchJob(Settings):
    kind: Literal["bench"]
    config: str = Field(
        ...,
        max_length=256 * 1024,
        description="sweep config TOML as `gateplan bench` reads; "
        "bench.tracks are shipped names or keys of `tracks`",
    )
    tracks: dict[UploadName, Annotated[str, Field(max_length=MAX_TEXT)]] = Field(
        default_factory=dict,
        max_length=MAX_UPLOADS,
        description="uploaded track texts by file name (.toml, .yaml or .yml; "
        "config.toml, sweep.toml and request.json are reserved)",
    )


class RaceJob(PlanRequest):
    """A race (plan, trajectory, flight) of one track: the `RaceSettings` `gateplan race`
    builds from the same values as flags, so both answer alike (the planner's own stopping
    rule when neither budget is given)."""

    kind: Literal["race"]
    flight: RemoteFlight = RemoteFlight()
    uncertainty: Uncertainty = "inflate"
    trial: int | None = Field(None, ge=0, lt=MAX_TRIALS)


JobRequest = Annotated[BenchJob | RaceJob, Field(discriminator="kind")]


class Problem(Settings):
    error: str = Field(description="one line: where, what, what was given")
    where: str = Field(description="the key path in the request body (or a header)")


class ErrorBody(Problem):
    """Every error answer: the first problem, and all of them when there are several."""

    problems: list[Problem] | None = None
