"""The sweep config file: read it, check every key, and report each problem on one line.

Other programs write these files, so the reader is strict: an unknown key, an unknown planner
or a parameter the planner does not have is an error naming the file and the key. The keys,
types, defaults and bounds are `experiments.settings.SweepConfig`'s.

    [bench]
    name = "quick"            # optional, default: the file's stem
    tracks = ["../tracks/aer1217.toml", "my_tracks/*.toml"]  # paths or globs, looked up
                              # relative to this file's folder and to the current directory
    seeds = [1, 2, 3]         # or a count: seeds = 10 means 0..9 (0 <= seed < 2**63)
    iterations = 1500         # budget per leg; and/or
    time_limit = 0.5          # seconds per leg (whichever ends first)
    fly = false               # fly every solved race in PyBullet
    min_success = 0.5         # optional, with trials: exit 5 when a trial set's success
                              # rate (track x planner x policy) is below it
    run_timeout = 300         # seconds; a run still going is killed and recorded as failed
    approach = 0.3            # approach-point distance either side of each gate (m)
    simplify = false          # path shortening (off: raw planner quality is compared)
    dims = 3                  # 2 = plan in x, y at the gates' height
    plugins = ["my_pkg.my_planners", "my_planners.py"]  # RUN CODE: installed modules, or .py
                              # files relative to this file; imported after the whole file
                              # validated, in this process and in every worker, so the
                              # planners they `register` can be named below; also
                              # $GATEPLAN_PLUGINS (comma separated module names)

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
import importlib.util
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from experiments.settings import SweepConfig, SweepSettings, validate
from planners.errors import ConfigError, InputError

__all__ = [
    "BenchConfig",
    "PlannerConfig",
    "ConfigError",
    "read_config",
    "resolve_config",
    "import_plugins",
    "resolve_plugins",
    "PLUGIN_ENV",
]

PLUGIN_ENV = "GATEPLAN_PLUGINS"


@dataclass(frozen=True)
class PlannerConfig:
    """One planner configuration of the sweep: a registered name plus parameter overrides."""

    label: str
    name: str
    params: tuple[tuple[str, Any], ...] = ()


@dataclass(frozen=True)
class BenchConfig:
    """A checked sweep: its validated settings (`settings.bench` holds the budgets, the axes
    and every other [bench] key, with the one set of defaults) and what reading the file
    resolved: the track files, the planner configurations, the plugins."""

    path: str  # absolute
    settings: SweepConfig
    tracks: tuple[str, ...]  # resolved absolute paths, in config order
    planners: tuple[PlannerConfig, ...]
    plugins: tuple[str, ...] = ()  # module names, or absolute .py paths

    @property
    def bench(self) -> SweepSettings:
        return self.settings.bench

    @property
    def name(self) -> str:
        return self.bench.name or Path(self.path).stem

    @property
    def flight(self) -> tuple[tuple[str, Any], ...]:
        """The [flight] table as written (the keys given, sorted): what a run's key hashes."""
        return tuple(sorted(self.settings.flight.model_dump(exclude_unset=True).items()))


def env_plugins() -> tuple[str, ...]:
    """Plugin modules named in $GATEPLAN_PLUGINS (comma separated)."""
    raw = os.environ.get(PLUGIN_ENV, "")
    return tuple(m.strip() for m in raw.split(",") if m.strip())


def resolve_plugins(entries: list[str], config_dir: Path, path: str) -> tuple[str, ...]:
    """Module names as they are; `.py` file paths made absolute against the config's folder
    (never the current directory). A file that does not exist is an error."""
    out, problems = [], []
    for i, entry in enumerate(entries):
        if entry.endswith(".py") or os.sep in entry or "/" in entry:
            p = Path(os.path.expanduser(entry))
            p = p if p.is_absolute() else config_dir / p
            if not p.is_file() or p.suffix != ".py":
                problems.append(
                    f"{path}: bench.plugins[{i}]: {entry!r}: no such .py file "
                    f"(looked in {p.parent})"
                )
            out.append(str(p.resolve()))
        elif all(part.isidentifier() for part in entry.split(".")):
            out.append(entry)
        else:
            problems.append(
                f"{path}: bench.plugins[{i}]: {entry!r} is neither a module name nor a .py file"
            )
    if problems:
        raise ConfigError(problems)
    return tuple(out)


def _import_file(path: str) -> None:
    name = "gateplan_plugin_" + "".join(c if c.isalnum() else "_" for c in path)
    if name in sys.modules:
        return
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise ImportError(f"cannot load {path}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise


def import_plugin(entry: str) -> None:
    """Import one plugin (a module name, or an absolute .py path); importing registers."""
    if entry.endswith(".py") and os.path.isabs(entry):
        _import_file(entry)
        return
    saved = list(sys.path)
    sys.path[:] = [p for p in sys.path if p != ""]  # "" is whatever folder we are in
    try:
        importlib.import_module(entry)
    finally:
        sys.path[:] = saved


def import_plugins(modules: tuple[str, ...] | list[str]) -> None:
    """Import $GATEPLAN_PLUGINS and `modules` (in a worker: the config's, already resolved)."""
    for m in list(env_plugins()) + list(modules):
        import_plugin(m)


def resolve_tracks(entries: list[str], config_dir: Path, path: str) -> list[str]:
    """Paths or globs, each looked up relative to the config's folder, else the current dir."""
    found: list[str] = []
    problems: list[str] = []
    for i, entry in enumerate(entries):
        key = f"bench.tracks[{i}]"
        pattern = os.path.expanduser(entry)
        bases = (
            [Path(pattern)]
            if os.path.isabs(pattern)
            else [config_dir / pattern, Path.cwd() / pattern]
        )
        matches: list[str] = []
        for base in bases:  # the config's folder first; the current one only if it has none
            for m in sorted(glob.glob(str(base), recursive=True)):
                r = str(Path(m).resolve())
                if os.path.isfile(r) and r not in matches:
                    matches.append(r)
            if matches:
                break
        if not matches:
            where = " and ".join(dict.fromkeys(str(b.parent.resolve()) for b in bases))
            what = "matches no file" if glob.has_magic(pattern) else "no such file"
            problems.append(f"{path}: {key}: {entry!r} {what} (looked in {where})")
        for m in matches:
            if m not in found:
                found.append(m)
    if problems:
        raise ConfigError(problems)
    return found


def _planners(config: SweepConfig, path: str) -> list[PlannerConfig]:
    """Each [[planners]] table against the registry (after the plugins registered theirs)."""
    from planners.registry import get_planner, resolve_params

    out, problems = [], []
    for i, t in enumerate(config.planners):
        where = f"planners[{i}]"
        try:
            spec = get_planner(t.name)
            resolve_params(spec, t.params, path, where)
        except ConfigError as e:
            problems.extend(e.lines)
            continue
        except InputError as e:
            problems.append(f"{path}: {where}.name: {e.lines[0]}")
            continue
        out.append(PlannerConfig(t.label or t.name, t.name, tuple(sorted(t.params.items()))))
    if problems:
        raise ConfigError(problems)
    return out


def _flight_available(path: str) -> None:
    from experiments.quiet import quiet_output

    try:
        with quiet_output():
            import experiments.flight  # noqa: F401
    except ImportError as e:
        raise ConfigError(f"{path}: bench.fly: the flight package is not available ({e})") from None


def read_config(path: str | os.PathLike) -> BenchConfig:
    """Read and check a sweep config; raises ConfigError listing every problem.

    Order matters: the whole file is checked first (keys, types, bounds, track and plugin
    paths) and only then are plugins imported (they run code), then the planner names and
    parameters checked against the registry, then every track loaded and validated.
    """
    from experiments.safe_parse import load_toml

    path = str(path)
    try:
        data = load_toml(path, "config file", ConfigError)
    except InputError as e:
        raise ConfigError(e.lines) from None
    return resolve_config(validate(SweepConfig, data, path), path)


def resolve_config(config: SweepConfig, path: str | os.PathLike) -> BenchConfig:
    """A validated sweep made runnable, as if read from the file `path` (its tracks and plugin
    files are relative to that file's folder; errors name it): the track and plugin paths
    resolved, the plugins imported, the planners and their parameters checked, every track
    loaded and validated. The service's jobs come in here with the settings they checked."""
    path = str(path)
    b = config.bench
    config_dir = Path(path).resolve().parent
    tracks = resolve_tracks([b.tracks] if isinstance(b.tracks, str) else b.tracks, config_dir, path)
    plugins = resolve_plugins(b.plugins, config_dir, path)
    if b.fly:
        _flight_available(path)
        if "crazyflow" in (*b.sims, config.flight.sim):
            from experiments.flight.settings import CRAZYFLOW_HINT, crazyflow_available

            if not crazyflow_available():
                raise ConfigError(
                    f"{path}: bench.sim: crazyflow is not installed; {CRAZYFLOW_HINT}"
                )
    sources = [(m, f"${PLUGIN_ENV}") for m in env_plugins()]
    sources += [(m, f"bench.plugins[{i}]") for i, m in enumerate(plugins)]
    problems = []
    for m, key in sources:
        try:
            import_plugin(m)
        except Exception as e:  # a plugin may fail in any way; say which and why
            problems.append(f"{path}: {key}: cannot import plugin {m!r}: {type(e).__name__}: {e}")
    if problems:
        raise ConfigError(problems)
    planners = _planners(config, path)

    from experiments.tracks import load_track

    for t in tracks:  # every track must load and validate before any run starts
        try:
            load_track(t, b.approach)
        except InputError as e:
            problems.extend(e.lines)
    if problems:
        raise ConfigError(problems)
    return BenchConfig(str(Path(path).resolve()), config, tuple(tracks), tuple(planners), plugins)
