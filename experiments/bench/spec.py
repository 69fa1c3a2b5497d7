"""One run of a sweep (track x planner config x seed) as a plain value with a stable key.

The key is what makes `--resume` exact: it is built from the run's inputs alone, so the same
config enumerates the same keys in the same order every time, on any machine.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

from experiments.bench.config import BenchConfig
from experiments.names import slug
from experiments.settings import (
    DEFAULT_RUN_TIMEOUT,
    PlanOptions,
    RaceSettings,
    SweepSettings,
    validate,
)

# The plan options a sweep sets once for all its runs ([bench] keys of the same name and
# meaning: the budget, approach, dims, simplify); the seed is an axis.
SWEPT_PLAN_OPTIONS = tuple(k for k in PlanOptions.model_fields if k in SweepSettings.model_fields)


@dataclass(frozen=True)
class RunSpec:
    """One run: its id, its place in the sweep, its track, and its `RaceSettings` (checked once,
    when the sweep is enumerated, and handed whole to `race()` by the worker)."""

    run_id: str
    index: int  # position in the sweep's enumeration
    track_path: str
    track_name: str
    track_text: str  # the file's content, so a remote worker can load the very same track
    label: str
    race: RaceSettings
    fly: bool = False
    plugins: tuple[str, ...] = ()
    timeout: float = DEFAULT_RUN_TIMEOUT
    key: str = ""  # what the result depends on, hashed (`run_key`): the --resume check

    # What the record rows read of the settings (`worker.base_row`, `leg_rows`).
    planner = property(lambda self: self.race.plan.planner)
    params = property(lambda self: self.race.plan.params)
    seed = property(lambda self: self.race.plan.seed)
    iterations = property(lambda self: self.race.plan.iterations)
    time_limit = property(lambda self: self.race.plan.time_limit)
    uncertainty = property(lambda self: self.race.uncertainty)
    trial = property(lambda self: self.race.trial)

    def to_dict(self) -> dict:
        """JSON-able, for a run's own process or a Dask worker; the settings as given (unset
        fields keep their defaults, and defaults that follow other fields follow them)."""
        d = {f.name: getattr(self, f.name) for f in fields(self)}
        d["race"] = self.race.model_dump(mode="json", exclude_unset=True)
        d["plugins"] = list(self.plugins)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> RunSpec:
        d = dict(d)
        d["race"] = validate(RaceSettings, d["race"], d["run_id"])
        d["plugins"] = tuple(d["plugins"])
        return cls(**d)

    def fingerprint(self) -> str:
        """What the result depends on (not where the files are, nor the timeout)."""
        return self.key


def track_names(paths: tuple[str, ...]) -> list[str]:
    """Short names for the tracks: the file stem, with the folder added where stems repeat."""
    stems = [Path(p).stem for p in paths]
    out = []
    for p, s in zip(paths, stems, strict=True):
        out.append(s if stems.count(s) == 1 else f"{Path(p).parent.name}-{s}")
    return out


def enumerate_runs(config: BenchConfig, timeout: float | None = None) -> list[RunSpec]:
    """Every run of the sweep, track-major then planner config, seed, policy, trial, method,
    simulator."""
    runs, axes = [], []  # axes: each run's trajectory method and simulator axis values
    names = track_names(config.tracks)
    for path, tname in zip(config.tracks, names, strict=True):
        text = Path(path).read_text(encoding="utf-8")
        for pc in config.planners:
            for seed, policy, trial, method, sim in _axes(config):
                tail = (
                    ""
                    if (policy, trial) == ("inflate", None)
                    else f"__{policy}" + ("" if trial is None else f"__trial{trial}")
                )
                tail += "" if method is None else f"__{method}"
                tail += "" if sim is None else f"__{sim}"
                run_id = f"{slug(tname)}__{slug(pc.label)}__seed{seed}{tail}"
                axes.append((method, sim))
                runs.append(
                    RunSpec(
                        run_id=run_id,
                        index=len(runs),
                        track_path=path,
                        track_name=tname,
                        track_text=text,
                        label=pc.label,
                        race=race_settings(
                            config, pc.name, pc.params, seed, (policy, trial), method, sim
                        ),
                        fly=config.bench.fly,
                        plugins=config.plugins,
                        timeout=float(timeout if timeout is not None else config.bench.run_timeout),
                    )
                )
    ids = [r.run_id for r in runs]
    if len(set(ids)) != len(ids):  # labels that differ only in characters slug() drops
        runs = [replace(r, run_id=f"{r.run_id}__{r.index}") for r in runs]
    return [replace(r, key=run_key(r, config, *axis)) for r, axis in zip(runs, axes, strict=True)]


def run_key(run: RunSpec, config: BenchConfig, method: str | None, sim: str | None) -> str:
    """The hash of the run's inputs as the config gave them (the [flight] table as written, the
    trajectory and simulator axes apart), so a sweep started by an earlier version resumes:
    the same inputs give the same key as they always did."""
    d: dict[str, Any] = {
        "run_id": run.run_id,
        "track_name": run.track_name,
        "track_text": hashlib.sha256(run.track_text.encode()).hexdigest(),
        "label": run.label,
        "planner": run.planner,
        "params": [list(kv) for kv in run.params.items()],
        "seed": run.seed,
        "iterations": config.bench.iterations,
        "time_limit": config.bench.time_limit,
        "fly": run.fly,
        "flight": [list(kv) for kv in config.flight],
        "approach": config.bench.approach,
        "simplify": config.bench.simplify,
        "dims": config.bench.dims,
        "plugins": list(run.plugins),
    }
    if (run.uncertainty, run.trial) != ("inflate", None):  # as before these axes existed
        d["uncertainty"], d["trial"] = run.uncertainty, run.trial
    if method is not None:
        d["trajectory"] = method
    if sim is not None:
        d["sim"] = sim
    return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()


def race_settings(
    config: BenchConfig,
    planner: str,
    params: tuple[tuple[str, Any], ...],
    seed: int,
    uncertainty: tuple[str, int | None],
    method: str | None,
    sim: str | None,
) -> RaceSettings:
    """One run's `RaceSettings`, checked like any user's: the config's plan and [flight]
    settings with this run's planner, seed, uncertainty policy and trial, trajectory method
    and simulator (None: the [flight] table's)."""
    plan = {k: getattr(config.bench, k) for k in SWEPT_PLAN_OPTIONS}
    plan.update(planner=planner, params=dict(params), seed=seed)
    flight = dict(config.flight)
    if method is not None:
        flight["method"] = method
    if sim is not None:
        flight["sim"] = sim
    policy, trial = uncertainty
    return validate(
        RaceSettings,
        {"plan": plan, "flight": flight, "uncertainty": policy, "trial": trial},
        config.path,
    )


def _axes(config: BenchConfig):
    b = config.bench
    trials = range(b.trials) if b.trials else (None,)
    for seed in b.seed_list:
        for policy in b.policies:
            for trial in trials:
                for method in b.methods:
                    for sim in b.sims:
                        yield seed, policy, trial, method, sim


def sweep_fingerprint(runs: list[RunSpec]) -> str:
    h = hashlib.sha256()
    for r in runs:
        h.update(f"{r.run_id}={r.fingerprint()}\n".encode())
    return h.hexdigest()
