"""The sweep config file: read it, check every key, and report each problem on one line.

Other programs write these files, so the reader is strict: an unknown key, an unknown planner
or a parameter the planner does not have is an error naming the file and the key.

    [bench]
    name = "quick"            # optional, default: the file's stem
    tracks = ["../tracks/aer1217.toml", "my_tracks/*.toml"]  # paths or globs, looked up
                              # relative to this file's folder and to the current directory
    seeds = [1, 2, 3]         # or a count: seeds = 10 means 0..9
    iterations = 1500         # budget per leg; and/or
    time_limit = 0.5          # seconds per leg (whichever ends first)
    fly = false               # fly every solved race in PyBullet
    run_timeout = 300         # seconds; a run still going is killed and recorded as failed
    approach = 0.3            # approach-point distance either side of each gate (m)
    simplify = false          # path shortening (off: raw planner quality is compared)
    dims = 3                  # 2 = plan in x, y at the gates' height
    plugins = ["my_pkg.my_planners"]  # modules imported first, in this process and in every
                              # worker, so the planners they `register` can be named below;
                              # also $GATEPLAN_PLUGINS (comma separated)

    [[planners]]              # one table per planner configuration
    label = "ours"            # optional, default: name; unique
    name = "biased-rrtstar"   # a registered planner
    goal_bias = 0.1           # any of its parameters (`gateplan planners` lists them)

    [flight]                  # FlightSettings fields: v_max, a_max, max_spacing, ...
    v_max = 2.0
"""

from __future__ import annotations

import glob
import importlib
import math
import os
import sys
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from experiments.errors import UserError
from experiments.quiet import quiet_output
from experiments.tracks.errors import Problems
from experiments.tracks.fields import boolean, check_keys, string
from planners.errors import InputError

BENCH_KEYS = {
    "name", "tracks", "seeds", "iterations", "time_limit", "fly", "plugins", "run_timeout",
    "approach", "simplify", "dims",
}
TOP_KEYS = {"bench", "planners", "flight"}
PLANNER_KEYS = {"label", "name"}
DEFAULT_RUN_TIMEOUT = 300.0
PLUGIN_ENV = "GATEPLAN_PLUGINS"
# Used to check [flight] keys only while the flight package is not importable yet.
FALLBACK_FLIGHT_KEYS = {"v_max", "a_max", "max_spacing", "ctrl_freq", "pyb_freq", "scaling", "gain"}


class ConfigError(UserError):
    """A sweep config could not be used; one line per problem, each naming file and key."""


class ConfigProblems(Problems):
    def raise_if_any(self) -> None:
        if self.items:
            raise ConfigError(self.lines())


@dataclass(frozen=True)
class PlannerConfig:
    """One planner configuration of the sweep: a registered name plus parameter overrides."""

    label: str
    name: str
    params: tuple[tuple[str, Any], ...] = ()

    @property
    def params_dict(self) -> dict[str, Any]:
        return dict(self.params)


@dataclass(frozen=True)
class BenchConfig:
    path: str
    name: str
    tracks: tuple[str, ...]  # resolved absolute paths, in config order
    seeds: tuple[int, ...]
    iterations: int | None
    time_limit: float | None
    fly: bool
    planners: tuple[PlannerConfig, ...]
    flight: tuple[tuple[str, Any], ...] = ()
    plugins: tuple[str, ...] = ()
    run_timeout: float = DEFAULT_RUN_TIMEOUT
    approach: float = 0.3
    simplify: bool = False
    dims: int = 3
    text: str = field(default="", repr=False)


def positive_number(p: Problems, table: dict, key: str, default: Any) -> float | None:
    """A finite number > 0 (seconds, metres) from [bench]; `default` when absent."""
    if key not in table:
        return default
    v = table[key]
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v <= 0:
        p.add(f"bench.{key}", f"expected a number > 0, got {v!r}")
        return None
    return float(v)


def env_plugins() -> tuple[str, ...]:
    """Plugin modules named in $GATEPLAN_PLUGINS (comma separated)."""
    raw = os.environ.get(PLUGIN_ENV, "")
    return tuple(m.strip() for m in raw.split(",") if m.strip())


def plugin_path() -> None:
    """Plugins are found like `python -m` finds modules: on sys.path and in the current dir."""
    cwd = os.getcwd()
    if cwd not in sys.path and "" not in sys.path:
        sys.path.insert(0, cwd)


def import_plugins(modules: tuple[str, ...] | list[str]) -> None:
    """Import each plugin module; importing it is what registers its planners."""
    plugin_path()
    for m in list(env_plugins()) + list(modules):
        importlib.import_module(m)


def resolve_tracks(p: Problems, entries: Any, config_dir: Path) -> list[str]:
    """Paths or globs, each looked up relative to the config's folder and to the current dir."""
    if isinstance(entries, str):
        entries = [entries]
    if not isinstance(entries, list) or not entries:
        p.add("bench.tracks", "expected a non-empty list of track paths or globs")
        return []
    found: list[str] = []
    for i, entry in enumerate(entries):
        key = f"bench.tracks[{i}]"
        if not isinstance(entry, str) or not entry:
            p.add(key, f"expected a path or glob, got {entry!r}")
            continue
        pattern = os.path.expanduser(entry)
        bases = [Path(pattern)] if os.path.isabs(pattern) else [config_dir / pattern,
                                                                Path.cwd() / pattern]
        matches: list[str] = []
        for base in bases:
            for m in sorted(glob.glob(str(base), recursive=True)):
                r = str(Path(m).resolve())
                if os.path.isfile(r) and r not in matches:
                    matches.append(r)
        if not matches:
            where = " and ".join(dict.fromkeys(str(b.parent.resolve()) for b in bases))
            what = "matches no file" if glob.has_magic(pattern) else "no such file"
            p.add(key, f"{entry!r} {what} (looked in {where})")
        for m in matches:
            if m not in found:
                found.append(m)
    return found


def read_seeds(p: Problems, table: dict) -> tuple[int, ...]:
    if "seeds" not in table:
        p.add("bench.seeds", "missing required key (a list of seeds or a count)")
        return ()
    v = table["seeds"]
    if isinstance(v, int) and not isinstance(v, bool):
        if v < 1:
            p.add("bench.seeds", f"a count must be >= 1, got {v}")
            return ()
        return tuple(range(v))
    if isinstance(v, list) and v and all(
        isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in v
    ):
        if len(set(v)) != len(v):
            p.add("bench.seeds", f"seeds repeat: {v}")
            return ()
        return tuple(v)
    p.add("bench.seeds", f"expected a count or a non-empty list of integers >= 0, got {v!r}")
    return ()


def value_fits(default: Any, value: Any) -> str:
    """'' if `value` can stand in for a parameter whose default is `default`, else what's wanted."""
    if default is None:
        return ""
    if isinstance(default, bool):
        return "" if isinstance(value, bool) else "true or false"
    if isinstance(default, int | float):
        ok = isinstance(value, int | float) and not isinstance(value, bool)
        if ok and isinstance(default, int) and not isinstance(value, int):
            return "an integer"
        if ok and not math.isfinite(value):
            return "a finite number"
        return "" if ok else ("an integer" if isinstance(default, int) else "a number")
    if isinstance(default, str):
        return "" if isinstance(value, str) else "a string"
    return "" if isinstance(value, type(default)) else f"a {type(default).__name__}"


def read_planners(p: Problems, entries: Any) -> list[PlannerConfig]:
    from planners.registry import get_planner

    if not isinstance(entries, list) or not entries:
        p.add("planners", "expected at least one [[planners]] table")
        return []
    out: list[PlannerConfig] = []
    labels: set[str] = set()
    for i, t in enumerate(entries):
        where = f"planners[{i}]"
        if not isinstance(t, dict):
            p.add(where, "expected a table")
            continue
        name = string(p, t, "name", where)
        label = string(p, t, "label", where, default=name)
        if name is None:
            continue
        try:
            spec = get_planner(name)
        except UserError as e:
            p.add(f"{where}.name", e.lines[0])
            continue
        if not spec.available:
            p.add(f"{where}.name", f"planner {name!r} is unavailable: {spec.reason}")
            continue
        params = {}
        for key in sorted(set(t) - PLANNER_KEYS):
            if key not in spec.defaults:
                known = ", ".join(sorted(spec.defaults)) or "none"
                p.add(f"{where}.{key}", f"unknown parameter of {name!r} (known: {known})")
                continue
            want = value_fits(spec.defaults[key], t[key])
            if want:
                p.add(f"{where}.{key}", f"expected {want}, got {t[key]!r}")
                continue
            params[key] = t[key]
        if label is None:
            continue
        if not label.strip() or any(c in label for c in "\n/\\"):
            p.add(f"{where}.label", f"a label needs text without newlines or slashes: {label!r}")
            continue
        if label in labels:
            p.add(f"{where}.label", f"label {label!r} is used twice; give each config a label")
            continue
        labels.add(label)
        out.append(PlannerConfig(label, name, tuple(sorted(params.items()))))
    return out


def flight_keys() -> tuple[set[str], str]:
    """The settings [flight] may hold, and '' or why flying is not available."""
    try:
        with quiet_output():
            from experiments.flight import FlightSettings
    except ImportError as e:
        return set(FALLBACK_FLIGHT_KEYS), f"the flight package is not available ({e})"
    return {f.name for f in fields(FlightSettings)} - {"gui", "video"}, ""


def read_flight(p: Problems, table: Any, fly: bool) -> dict[str, Any]:
    keys, missing = flight_keys()
    if fly and missing:
        p.add("bench.fly", missing)
    if table is None:
        return {}
    table = check_keys(p, table, "flight", keys)
    out = {}
    for k, v in table.items():
        if k not in keys:
            continue
        if not isinstance(v, int | float | str | bool):
            p.add(f"flight.{k}", f"expected a number, string or boolean, got {v!r}")
            continue
        out[k] = v
    return out


def read_config(path: str | os.PathLike) -> BenchConfig:
    """Read and check a sweep config; raises ConfigError listing every problem."""
    from experiments.safe_parse import load_toml

    path = str(path)
    p = ConfigProblems(path)
    try:
        data = load_toml(path, "config file")
    except InputError as e:
        raise ConfigError(e.lines) from None
    text = Path(path).read_text(encoding="utf-8")
    check_keys(p, data, "", TOP_KEYS)
    if "bench" not in data:
        p.add("bench", "missing required table [bench]")
    b = check_keys(p, data.get("bench", {}), "bench", BENCH_KEYS)

    plugins: tuple[str, ...] = ()
    raw_plugins = b.get("plugins", [])
    if not isinstance(raw_plugins, list) or not all(isinstance(m, str) for m in raw_plugins):
        p.add("bench.plugins", f"expected a list of module names, got {raw_plugins!r}")
    else:
        plugins = tuple(raw_plugins)
    sources = [(m, f"${PLUGIN_ENV}") for m in env_plugins()]
    sources += [(m, "bench.plugins") for m in plugins]
    plugin_path()
    for m, key in sources:
        try:
            importlib.import_module(m)
        except Exception as e:  # a plugin may fail in any way; say which and why
            p.add(key, f"cannot import plugin {m!r}: {type(e).__name__}: {e}")

    name = string(p, b, "name", "bench", default=Path(path).stem)
    tracks: list[str] = []
    if "tracks" in b:
        tracks = resolve_tracks(p, b["tracks"], Path(path).resolve().parent)
    elif "bench" in data:
        p.add("bench.tracks", "missing required key")
    seeds = read_seeds(p, b) if "bench" in data else ()
    iterations = None
    if "iterations" in b:
        v = b["iterations"]
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            p.add("bench.iterations", f"expected an integer >= 1, got {v!r}")
        else:
            iterations = v
    time_limit = positive_number(p, b, "time_limit", None)
    if "bench" in data and "iterations" not in b and "time_limit" not in b:
        p.add("bench", "a budget is required: iterations and/or time_limit per leg")
    fly = boolean(p, b, "fly", "bench", False)
    run_timeout = positive_number(p, b, "run_timeout", DEFAULT_RUN_TIMEOUT)
    approach = positive_number(p, b, "approach", 0.3)
    simplify = boolean(p, b, "simplify", "bench", False)
    dims = b.get("dims", 3)
    if dims not in (2, 3) or isinstance(dims, bool):
        p.add("bench.dims", f"expected 2 (plan in x, y at the gates' height) or 3, got {dims!r}")
    planners = read_planners(p, data.get("planners"))
    flight = read_flight(p, data.get("flight"), fly)
    p.raise_if_any()

    from experiments.tracks import load_track

    problems: list[str] = []
    for t in tracks:  # every track must load and validate before any run starts
        try:
            load_track(t, approach)
        except (UserError, InputError) as e:
            problems.extend(e.lines)
    if problems:
        raise ConfigError(problems)
    return BenchConfig(
        path=str(Path(path).resolve()), name=name, tracks=tuple(tracks), seeds=seeds,
        iterations=iterations, time_limit=time_limit, fly=fly, planners=tuple(planners),
        flight=tuple(sorted(flight.items())), plugins=plugins,
        run_timeout=run_timeout or DEFAULT_RUN_TIMEOUT, approach=approach or 0.3,
        simplify=simplify, dims=dims if dims in (2, 3) else 3, text=text,
    )
