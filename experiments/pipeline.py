"""Plan -> trajectory -> flight: `race()`, the one call every entry point makes for a race.

`gateplan race` and `fly`, the sweep worker and the planning service all run `race()`, so a
race means the same wherever it is asked for. Stages report as they finish (`on_stage`), for
a command line that shows progress or writes each stage's file at once.
"""

from __future__ import annotations

import os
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
    traj = flight = flown = None
    if plan_.solved and until != "plan":
        t0 = time.perf_counter()
        racing = None
        if settings.flight.method == "time-optimal":  # the vehicle's thrust and lean limits
            from experiments.flight.limits import racing_options

            racing = racing_options()
        if policy == "replan" and racing is not None:
            from experiments.flight.sensing import unseen_uncertain, zone_latency, zoned_racing

            # gates whose true pose is still unknown: the line slows where each may be seen,
            # so the replan that sees it can still reach its true opening
            racing = zoned_racing(
                racing,
                track.nominal(),
                unseen_uncertain(track, track.order),
                zone_latency(settings.flight.latency),
                settings.flight.trajectory.a_max,
            )
        flown = flown_plan(plan_, world, settings.flight)
        traj = build_trajectory(flown, world, settings.flight, racing=racing)
        stage("trajectory", t0, traj)
    if traj is not None and until == "flight":
        t0 = time.perf_counter()
        replanner = _replanner(track, truth, settings, flown) if policy == "replan" else None
        if settings.flight.sim == "crazyflow":
            from experiments.flight.crazyflow_flight import fly_trajectory_crazyflow

            flight = fly_trajectory_crazyflow(traj, truth, settings.flight, replanner=replanner)
        else:
            from experiments.flight import fly_trajectory

            flight = fly_trajectory(traj, truth, settings.flight, replanner=replanner)
        stage("flight", t0, flight)
    return RaceResult(plan_, traj, flight, tuple(stages), settings, truth)


def _replanner(track: Track, truth: Track, settings: RaceSettings, plan=None):
    """The in-flight replanner of a `replan` race over the true track `truth` (`plan`: the
    path flown first, whose legs a replan keeps where they are still free)."""
    from experiments.flight.sensing import Replanner

    return Replanner(
        track,
        truth,
        settings.plan,
        settings.flight.trajectory,
        settings.flight.ctrl_freq,
        latency=settings.flight.latency,
        run_out=settings.flight.from_ground,
        flown=plan,
    )


REPLAN_SHARES = 2  # a replanning crazyflow trial set flies in this many processes


def _replan_share(
    track: Track, truths: list[Track], settings: RaceSettings, traj, flown=None
) -> list:
    """The flights of `truths` (true tracks), their worlds advancing together in one crazyflow
    child, each with its own replanner (`flown`: the path flown first)."""
    from experiments.flight.crazyflow_flight import fly_replanning

    replanners = [_replanner(track, truth, settings, flown) for truth in truths]
    return fly_replanning([traj] * len(truths), truths, settings.flight, replanners)


def _replan_in_shares(
    track: Track, truths: list[Track], settings: RaceSettings, traj, flown=None
) -> list:
    """`_replan_share` over `REPLAN_SHARES` consecutive shares of the trials, in as many
    processes at once (the machine's CPUs allowing): the replans' planning is most of a
    replanning trial set's work, and one process plans one replan at a time (measured: 20
    level-2 trials took 62 s in two processes against 96 s in one). The shares depend on the
    trial count alone, so a trial set flies the same on any machine."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    size = -(-len(truths) // REPLAN_SHARES)
    shares = [truths[i : i + size] for i in range(0, len(truths), size)]
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    workers = max(1, min(len(shares), cpus or 1))
    # forked: a script calling race_trials needs no `if __name__ == "__main__"` guard (spawn
    # would import it again), and the shares start without importing the library again
    method = "fork" if "fork" in mp.get_all_start_methods() else "spawn"
    with ProcessPoolExecutor(workers, mp_context=mp.get_context(method)) as pool:
        futures = [
            pool.submit(_replan_share, track, share, settings, traj, flown) for share in shares
        ]
        return [f for fut in futures for f in fut.result()]


def flown_plan(plan, world: World, flight: FlightSettings):
    """The plan's path as the flight flies it: on lsy's clock (`from_ground`: from rest on the
    ground and on past the last gate, `planners.motion.racing_ground`) or as planned."""
    if not flight.from_ground:
        return plan
    from planners.motion.racing_ground import lsy_plan

    return lsy_plan(plan, world)


def race_trials(track: Track, settings: RaceSettings, trials: range) -> list[RaceResult]:
    """The races of `trials` (true tracks of the plan's seed), in order. In crazyflow the plan
    and trajectory are made once (they do not depend on the truth: `replan` plans on the
    nominal track too) and the trials fly together: one batched simulation of N worlds, or,
    with replanning, N worlds advancing a control step at a time, each with its own
    replanner; in PyBullet each trial is a `race()`."""
    trials = list(trials)
    if settings.flight.sim != "crazyflow" or not trials:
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
    trajs = [base.trajectory] * len(trials)
    flown = None
    if settings.uncertainty == "replan":
        flown = flown_plan(base.plan, World.from_track(track.nominal()), settings.flight)
    if settings.uncertainty == "replan" and len(truths) > 1:
        flights = _replan_in_shares(track, truths, settings, base.trajectory, flown)
    elif settings.uncertainty == "replan":
        flights = _replan_share(track, truths, settings, base.trajectory, flown)
    else:
        flights = fly_batch(trajs, truths, settings.flight)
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
