"""A job request become a job's `input/` folder: checked against the settings models and the
server's caps, every track written into the folder, `request.json` for the runner.

A comparison's sweep config is kept as the user wrote it (`input/sweep.toml`): its tracks are
the names it gives, written beside it (an uploaded file under its own name; a shipped track
copied, and a bare name like "forest" linked to the copy), so `gateplan bench input/sweep.toml`
in the job's folder runs the same sweep. The runner does not read that file back: it runs the
validated `SweepConfig` kept in `request.json` (`run_sweep(opts, settings)`). A race is a
`RaceSettings` (`request.json`), built from the request as `gateplan race` builds it from its
flags.
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path
from typing import Any

from experiments.outputs import write_json, write_text
from experiments.service.jobs import JobLimits
from experiments.service.ops import (
    RequestError,
    check_text,
    guard_track_text,
    shipped_track_files,
)
from planners.errors import ConfigError

# Names an upload may not take: the job's own files in `input/`.
RESERVED = frozenset({"config.toml", "sweep.toml", "request.json"})


def parse_config_text(text: str) -> dict:
    """A job's sweep config text, parsed by the hardened reader (bounded nesting and values)."""
    from experiments.safe_parse import loads_toml

    class _Bad(RequestError):
        def __init__(self, lines) -> None:
            super().__init__(lines, "config")

    return loads_toml(text, "config", _Bad)


def sweep_settings(data: dict):
    """The config as the sweep reads it (`SweepConfig`), or a 422 naming every problem."""
    from experiments.settings import SweepConfig, validate

    try:
        return validate(SweepConfig, data, "config")
    except ConfigError as e:
        raise RequestError(e.lines, "config") from None


def total_runs(config) -> int:
    """Runs of a sweep over every axis: tracks x planners x seeds x trials x policies x methods
    (counted, not enumerated: a hostile count costs nothing)."""
    b = config.bench
    tracks = 1 if isinstance(b.tracks, str) else len(b.tracks)
    return math.prod(
        (
            tracks,
            len(config.planners),
            len(b.seed_list) if isinstance(b.seeds, list) else b.seeds,
            b.trials or 1,
            len(b.policies),
            len(b.methods),
        )
    )


def check_caps(config, limits: JobLimits) -> None:
    b = config.bench
    for key, value, cap, unit in (
        ("iterations", b.iterations, limits.max_iterations, " per leg"),
        ("time_limit", b.time_limit, limits.max_time_limit, " s per leg"),
        ("run_timeout", b.run_timeout, limits.max_run_timeout, " s"),
    ):
        if value is not None and value > cap:
            raise RequestError(
                f"config.bench.{key}: at most {cap:g}{unit} on this server, got {value:g}",
                f"config.bench.{key}",
            )
    if b.plugins:
        raise RequestError(
            "config.bench.plugins: a request cannot load plugins", "config.bench.plugins"
        )
    n = total_runs(config)
    if n > limits.max_runs:
        raise RequestError(
            f"config: {n} runs (tracks x planners x seeds x trials x policies x methods), at "
            f"most {limits.max_runs} per job on this server",
            "config.bench",
        )


def uses_racing_line(config) -> bool:
    methods = {m for m in config.bench.methods if m is not None} or {config.flight.method}
    return config.bench.fly and "time-optimal" in methods


def _check_entry(entry: str, where: str) -> None:
    if (
        not entry
        or "/" in entry
        or "\\" in entry
        or "\x00" in entry
        or entry.startswith(".")
        or any(c in entry for c in "*?[]")
    ):
        raise RequestError(
            f"{where}: expected a shipped track name or the name of a track in 'tracks', got "
            f"{entry[:80]!r} (no paths or globs)",
            where,
        )


def write_tracks(entries: list[str], uploads: dict[str, str], folder: Path) -> None:
    """Each track the config names, written into `folder` under that name."""
    shipped = shipped_track_files()
    for name in uploads:
        if name in RESERVED:
            raise RequestError(f"tracks.{name}: a reserved name; rename the file", "tracks")
    for i, entry in enumerate(entries):
        where = f"config.bench.tracks[{i}]"
        _check_entry(entry, where)
        target = folder / entry
        if entry in uploads:
            guard_track_text(uploads[entry], None, entry)
            if Path(entry).suffix.lower() not in (".toml", ".yaml", ".yml"):
                raise RequestError(
                    f"tracks.{entry}: an uploaded track's name ends .toml, .yaml or .yml",
                    "tracks",
                )
            write_text(target, uploads[entry])
        elif entry in shipped:
            src = Path(shipped[entry])
            if src.name != entry:  # a bare name: the copy, and the name linked to it
                shutil.copyfile(src, folder / src.name)
                target.symlink_to(src.name)
            else:
                shutil.copyfile(src, target)
        elif Path(entry).stem in shipped and Path(shipped[Path(entry).stem]).name == entry:
            shutil.copyfile(shipped[Path(entry).stem], target)
        else:
            names = ", ".join([*shipped, *uploads])
            raise RequestError(f"{where}: unknown track {entry!r} (known: {names})", where)


def prepare_bench(folder: Path, config_text: str, uploads: dict[str, str], limits: JobLimits):
    """Check a comparison and write its input; (name, lane, total runs)."""
    check_text(config_text, "config")
    data = parse_config_text(config_text)
    config = sweep_settings(data)
    check_caps(config, limits)
    if config.bench.fly:
        check_simulator([*config.bench.sims, config.flight.sim], "config.bench.sim")
    b = config.bench
    entries = [b.tracks] if isinstance(b.tracks, str) else list(b.tracks)
    write_tracks(entries, uploads, folder)
    write_text(folder / "sweep.toml", config_text)  # the user's file: `gateplan bench` runs it
    settings = config.model_dump(mode="json", exclude_unset=True)  # what the runner runs
    request = {"kind": "bench", "config": "sweep.toml", "settings": settings}
    write_json(folder / "request.json", request)
    return b.name or "sweep", "line" if uses_racing_line(config) else "plan", total_runs(config)


def race_settings(req: Any):
    """The `RaceSettings` of a race request: what `gateplan race` builds from the same values
    given as flags (plan settings as given, the flight's on top of the defaults)."""
    from experiments.flight.settings import FlightSettings
    from experiments.settings import PlanSettings, RaceSettings

    plan_keys = set(PlanSettings.model_fields)
    given = req.model_dump(exclude_unset=True)
    plan = PlanSettings(**{k: v for k, v in given.items() if k in plan_keys})
    flight = FlightSettings(**req.flight.model_dump(exclude_unset=True))
    extra = {k: given[k] for k in ("uncertainty", "trial") if k in given}
    return RaceSettings(plan=plan, flight=flight, **extra)


def check_simulator(sims, where: str) -> None:
    """A flight in crazyflow on a server without the extra: one 422 line when the job is
    submitted, not a failed job later (the check `gateplan race` and `bench` make)."""
    from experiments.flight.settings import CRAZYFLOW_HINT, crazyflow_available

    if "crazyflow" in sims and not crazyflow_available():
        raise RequestError(
            f"{where}: crazyflow is not installed on this server ({CRAZYFLOW_HINT})", where
        )


def prepare_race(folder: Path, req: Any) -> tuple[str, str, int]:
    """Write a race's input (its track and settings); (name, lane, 1)."""
    settings = race_settings(req)
    check_simulator([settings.flight.sim], "flight.sim")
    if req.track_name is not None:
        shipped = shipped_track_files()
        if req.track_name not in shipped:
            raise RequestError(
                f"track_name: unknown track {req.track_name!r}; shipped: {', '.join(shipped)}",
                "track_name",
            )
        src = Path(shipped[req.track_name])
        track_file = src.name
        shutil.copyfile(src, folder / track_file)
    else:
        from experiments.service.ops import private_name

        fmt = guard_track_text(req.track, req.format, req.filename)
        track_file = private_name(req.filename, fmt)
        if track_file in RESERVED:
            track_file = "track" + Path(track_file).suffix
        write_text(folder / track_file, req.track)
    write_json(
        folder / "request.json",
        {"kind": "race", "track": track_file, "settings": settings.model_dump(mode="json")},
    )
    name = f"race {Path(track_file).stem} {settings.plan.planner}"
    return name, "line" if settings.flight.method == "time-optimal" else "plan", 1
