"""Plan -> trajectory -> flight: `race()`, the one call every entry point makes for a race.

`gateplan race` and `fly`, the sweep worker and the planning service all run `race()`, so a
race means the same wherever it is asked for. Stages report as they finish (`on_stage`), for
a command line that shows progress or writes each stage's file at once.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

from collision.track import Track
from collision.world import World
from experiments.flight.settings import FlightSettings
from experiments.settings import PlanSettings, RaceSettings, validate
from planners.errors import TrackError
from planners.motion.curve import Trajectory
from planners.motion.trajectory import build_trajectory
from planners.race import RacePlan, plan_with

__all__ = ["Stage", "RaceResult", "race", "race_trials"]

WARMUP_STAGE_S = 0.010  # a warm-up longer than this is a stage line of its own


@dataclass(frozen=True)
class Stage:
    """One finished stage: its name ("warmup", "plan", "trajectory", "flight"), its wall time,
    its value. "warmup" (the process's one-time costs before the plan's clock, value: seconds)
    appears only when it took more than `WARMUP_STAGE_S`; "plan" never includes it."""

    name: str
    seconds: float
    value: Any


@dataclass(frozen=True)
class RaceResult:
    """A race's plan, and its trajectory and flight when they were made (None otherwise)."""

    plan: RacePlan
    trajectory: Trajectory | None
    flight: Any  # experiments.flight.FlightResult | None (not imported: PyBullet is slow)
    stages: tuple[Stage, ...]
    settings: RaceSettings
    true_track: Track | None = None  # the track flown (the drawn truth of `settings.trial`)

    @property
    def success(self) -> bool:
        return bool(self.plan.solved and self.flight is not None and self.flight.success)

    def to_dict(self) -> dict:
        return {
            "plan": self.plan.to_dict(),
            "trajectory": self.trajectory.to_dict() if self.trajectory is not None else None,
            "flight": self.flight.to_dict() if self.flight is not None else None,
            "stages": {s.name: s.seconds for s in self.stages},
            "settings": self.settings.model_dump(),
        }

    @property
    def failure(self) -> str:
        """Why the race failed ("" when it succeeded)."""
        if not self.plan.solved:
            return self.plan.failure or "planning failed"
        if self.flight is None:
            return "not flown"
        return self.flight.failure


def race(
    track: Track,
    settings: RaceSettings | None = None,
    *,
    world: World | None = None,
    until: Literal["plan", "trajectory", "flight"] = "flight",
    on_stage: Callable[[Stage], None] | None = None,
    **plan: Any,
) -> RaceResult:
    """Plan `track`, build the verified trajectory and fly it (or stop after `until`).

    `settings` (or keyword arguments of `PlanSettings`: `planner=`, `seed=`, `iterations=`,
    ...) say how; an unsolved plan stops after planning (`trajectory` and `flight` None), a
    trajectory that cannot be made free raises `planners.motion.trajectory.TrajectoryError`.
    """
    if plan:
        base = settings.plan.model_dump(exclude_unset=True) if settings else {}
        extra = settings.model_dump(include={"uncertainty", "trial"}) if settings else {}
        settings = RaceSettings(
            plan=validate(PlanSettings, {**base, **plan}, "race"),
            flight=settings.flight if settings else FlightSettings(),
            **extra,
        )
    settings = settings or RaceSettings()
    settings.flight.check()
    policy = settings.uncertainty
    if policy == "inflate":  # the one policy a gate closed by the inflation cannot fly
        from experiments.tracks.validate import validate_track

        problems = validate_track(track, settings.plan.approach, "inflate")
        if problems:
            raise TrackError(
                [
                    *problems,
                    f"{track.source or track.name}: uncertainty: "
                    "'inflate' cannot fly this track; 'nominal' or 'replan' can",
                ]
            )
    truth = track
    if settings.trial is not None:
        from experiments.trials import true_track

        truth = true_track(track, settings.plan.seed, settings.trial, settings.plan.approach)
    planned = track if policy == "inflate" else track.nominal()
    world = world if world is not None else World.from_track(planned)
    stages: list[Stage] = []

    def stage(name: str, t0: float, value: Any) -> None:
        stages.append(Stage(name, time.perf_counter() - t0, value))
        if on_stage is not None:
            on_stage(stages[-1])

    t0 = time.perf_counter()
    plan_ = plan_with(planned, settings.plan, world)
    if plan_.warmup_s > WARMUP_STAGE_S:  # the process's one-time costs, not the plan's
        stages.append(Stage("warmup", plan_.warmup_s, plan_.warmup_s))
        if on_stage is not None:
            on_stage(stages[-1])
    stage("plan", t0 + plan_.warmup_s, plan_)
    traj = flight = None
    if plan_.solved and until != "plan":
        t0 = time.perf_counter()
        racing = None
        if settings.flight.method == "time-optimal":  # the vehicle's thrust and lean limits
            from experiments.flight.fly import racing_options

            racing = racing_options()
        traj = build_trajectory(
            flown_plan(plan_, world, settings.flight), world, settings.flight, racing=racing
        )
        stage("trajectory", t0, traj)
    if traj is not None and until == "flight" and settings.flight.sim == "crazyflow":
        from experiments.flight.crazyflow_flight import fly_trajectory_crazyflow

        t0 = time.perf_counter()
        flight = fly_trajectory_crazyflow(traj, truth, settings.flight)
        stage("flight", t0, flight)
    elif traj is not None and until == "flight":
        from experiments.flight import fly_trajectory

        t0 = time.perf_counter()
        replanner = None
        if policy == "replan":
            from experiments.flight.sensing import Replanner

            replanner = Replanner(
                track,
                truth,
                settings.plan,
                settings.flight.trajectory,
                settings.flight.ctrl_freq,
                latency=settings.flight.latency,
                run_out=settings.flight.from_ground,
            )
        flight = fly_trajectory(traj, truth, settings.flight, replanner=replanner)
        stage("flight", t0, flight)
    return RaceResult(plan_, traj, flight, tuple(stages), settings, truth)


def flown_plan(plan, world: World, flight: FlightSettings):
    """The plan's path as the flight flies it: on lsy's clock (`from_ground`: from rest on the
    ground and on past the last gate, `planners.motion.racing_ground`) or as planned."""
    if not flight.from_ground:
        return plan
    from planners.motion.racing_ground import lsy_plan

    return lsy_plan(plan, world)


def race_trials(track: Track, settings: RaceSettings, trials: range) -> list[RaceResult]:
    """The races of `trials` (true tracks of the plan's seed), in order. In crazyflow without
    replanning the plan and trajectory are made once (they do not depend on the truth) and the
    trials fly as one batched simulation of N worlds; otherwise each trial is a `race()`."""
    trials = list(trials)
    if settings.flight.sim != "crazyflow" or settings.uncertainty == "replan" or not trials:
        return [race(track, settings.model_copy(update={"trial": k})) for k in trials]
    from experiments.flight.crazyflow_flight import fly_batch
    from experiments.trials import true_track

    base = race(track, settings.model_copy(update={"trial": None}), until="trajectory")
    per = [settings.model_copy(update={"trial": k}) for k in trials]
    if base.trajectory is None:  # unsolved: every trial fails the same way, unflown
        return [RaceResult(base.plan, None, None, base.stages, s) for s in per]
    p = settings.plan
    truths = [true_track(track, p.seed, k, p.approach) for k in trials]
    t0 = time.perf_counter()
    flights = fly_batch([base.trajectory] * len(trials), truths, settings.flight)
    each = Stage("flight", (time.perf_counter() - t0) / len(trials), None)
    return [
        RaceResult(
            base.plan,
            base.trajectory,
            f,
            (*base.stages, Stage(each.name, each.seconds, f)),
            s,
            truth,
        )
        for f, s, truth in zip(flights, per, truths, strict=True)
    ]
