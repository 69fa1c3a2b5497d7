"""One run of a sweep (track x planner config x seed) as a plain value with a stable key.

The key is what makes `--resume` exact: it is built from the run's inputs alone, so the same
config enumerates the same keys in the same order every time, on any machine.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from collision.track import DEFAULT_DIMS
from experiments.bench.config import BenchConfig
from experiments.names import slug
from experiments.settings import DEFAULT_RUN_TIMEOUT
from planners.gates import DEFAULT_APPROACH


@dataclass(frozen=True)
class RunSpec:
    run_id: str
    index: int  # position in the sweep's enumeration
    track_path: str
    track_name: str
    track_text: str  # the file's content, so a remote worker can load the very same track
    label: str
    planner: str
    params: tuple[tuple[str, Any], ...]
    seed: int
    iterations: int | None
    time_limit: float | None
    fly: bool = False
    flight: tuple[tuple[str, Any], ...] = ()
    approach: float = DEFAULT_APPROACH
    simplify: bool = False
    dims: int = DEFAULT_DIMS
    plugins: tuple[str, ...] = ()
    timeout: float = DEFAULT_RUN_TIMEOUT
    uncertainty: str = "inflate"
    trial: int | None = None
    trajectory: str | None = None  # the trajectory method axis (None: the [flight] method)
    sim: str | None = None  # the simulator axis (None: the [flight] sim)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["params"] = [list(kv) for kv in self.params]
        d["flight"] = [list(kv) for kv in self.flight]
        d["plugins"] = list(self.plugins)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> RunSpec:
        d = dict(d)
        d["params"] = tuple((k, v) for k, v in d["params"])
        d["flight"] = tuple((k, v) for k, v in d["flight"])
        d["plugins"] = tuple(d["plugins"])
        return cls(**d)

    def fingerprint(self) -> str:
        """What the result depends on (not where the files are, nor the timeout)."""
        d = self.to_dict()
        for k in ("track_path", "timeout", "index"):
            d.pop(k)
        if d["uncertainty"] == "inflate" and d["trial"] is None:  # as before these existed
            del d["uncertainty"], d["trial"]
        if d["trajectory"] is None:  # as before the axis existed
            del d["trajectory"]
        if d["sim"] is None:
            del d["sim"]
        d["track_text"] = hashlib.sha256(self.track_text.encode()).hexdigest()
        return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()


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
    runs = []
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
                runs.append(
                    RunSpec(
                        run_id=f"{slug(tname)}__{slug(pc.label)}__seed{seed}{tail}",
                        index=len(runs),
                        track_path=path,
                        track_name=tname,
                        track_text=text,
                        label=pc.label,
                        planner=pc.name,
                        params=pc.params,
                        seed=seed,
                        iterations=config.iterations,
                        time_limit=config.time_limit,
                        fly=config.fly,
                        flight=config.flight,
                        approach=config.approach,
                        simplify=config.simplify,
                        dims=config.dims,
                        plugins=config.plugins,
                        timeout=float(timeout if timeout is not None else config.run_timeout),
                        uncertainty=policy,
                        trial=trial,
                        trajectory=method,
                        sim=sim,
                    )
                )
    ids = [r.run_id for r in runs]
    if len(set(ids)) != len(ids):  # labels that differ only in characters slug() drops
        runs = [RunSpec(**{**r.__dict__, "run_id": f"{r.run_id}__{r.index}"}) for r in runs]
    return runs


def _axes(config: BenchConfig):
    trials = range(config.trials) if config.trials else (None,)
    for seed in config.seeds:
        for policy in config.uncertainty:
            for trial in trials:
                for method in config.trajectory:
                    for sim in config.sim:
                        yield seed, policy, trial, method, sim


def sweep_fingerprint(runs: list[RunSpec]) -> str:
    h = hashlib.sha256()
    for r in runs:
        h.update(f"{r.run_id}={r.fingerprint()}\n".encode())
    return h.hexdigest()
