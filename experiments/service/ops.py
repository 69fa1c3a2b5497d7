"""One function per operation, below the transport: what a request asks, as library calls.

They take plain values (track text or a shipped name, planner, budget ...) and return plain
JSON-ready dicts, calling the same functions the command line calls (the track readers and
`validate_track`, `plan_with`, `RacePlan.to_dict`, `build_trajectory`) with the same settings
models, so `POST /api/plan` answers exactly what `gateplan plan` writes. Track text from a
request is checked by `guard_track_text` and then read from a private temporary file; error
lines never name that file (nor any server path).
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import re
import tempfile
from collections import OrderedDict
from pathlib import Path
from typing import Any

import numpy as np

from collision.gates import DEFAULT_APPROACH
from planners.errors import GateplanError, InputError
from planners.finite import finite

FORMATS = ("native", "scg", "lsy")


class RequestError(InputError):
    """Bad request content: `where` is the key path in the request body."""

    def __init__(self, lines: str | list[str], where: str = "") -> None:
        super().__init__(lines)
        self.where = where


def shipped_track_files() -> dict[str, str]:
    """Shipped track name -> file, every format: the stem, or the file name where a TOML
    twin already has the stem (aer1217 and aer1217.yaml)."""
    return dict(_shipped_track_files())


@functools.cache
def _shipped_track_files() -> tuple[tuple[str, str], ...]:
    """Globbed once per process: the package's tracks do not change under a running server
    (a glob per plan request cost more than the track cache lookup it guards)."""
    from experiments.tracks import default_track_path

    folder = Path(default_track_path()).parent
    out: dict[str, str] = {}
    for pattern in ("*.toml", "*.yaml", "*.yml"):
        for p in sorted(folder.glob(pattern)):
            out[p.name if p.stem in out else p.stem] = str(p)
    return tuple(out.items())


def list_tracks() -> list[dict]:
    from experiments.tracks import DEFAULT_TRACK, load_track

    out = []
    for name, path in shipped_track_files().items():
        track = load_track(path)
        out.append(
            {
                "name": name,
                "title": track.name,
                "description": track.description,
                "format": _file_format(path),
                "gates": len(track.gates),
                "poles": len(track.obstacles),
                "default": Path(path).name == DEFAULT_TRACK,
            }
        )
    return out


def _file_format(path: str) -> str:
    if path.endswith((".yaml", ".yml")):
        return "scg"
    from experiments.tracks import is_lsy
    from experiments.tracks.native import parse_toml

    return "lsy" if is_lsy(parse_toml(path)) else "native"


_TOML_LINE = re.compile(r"\s*(\[|[A-Za-z0-9_.\"'-]+\s*=)")
_LSY_TABLE = re.compile(r"^\s*\[\s*env\s*[.\]]", re.MULTILINE)


def check_text(text: str, where: str) -> None:
    """Text a request gives: no NUL, and encodable (JSON may carry a lone surrogate)."""
    if "\x00" in text:
        raise RequestError(f"{where}: contains a NUL character (not a text file)", where)
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        raise RequestError(f"{where}: not valid Unicode text (a lone surrogate)", where) from None


def guard_track_text(text: str, fmt: str | None, filename: str | None = None) -> str:
    """The track's format ('native', 'scg', 'lsy'): given, or from the file name's suffix as
    the CLI does, or sniffed from the first line that says (a TOML table or `key =`). The
    text itself is parsed once, by the track readers, through `experiments.safe_parse`
    (bounded nesting and size, YAML aliases refused): a hostile text is refused there."""
    suffix = Path(filename or "").suffix.lower()
    if fmt is not None and fmt not in FORMATS:
        raise RequestError(f"format: expected one of {', '.join(FORMATS)}, got {fmt!r}", "format")
    check_text(text, "track")
    if fmt is None:
        if suffix in (".yaml", ".yml"):
            return "scg"
        if suffix != ".toml":
            first = next(
                (
                    line
                    for line in text.splitlines()
                    if line.strip() and not line.lstrip().startswith("#")
                ),
                "",
            )
            if first and not _TOML_LINE.match(first):
                return "scg"
        return "lsy" if _LSY_TABLE.search(text) else "native"
    if fmt != "scg":
        sniffed = "lsy" if _LSY_TABLE.search(text) else "native"
        if fmt != sniffed:
            raise RequestError(f"format: the text reads as {sniffed!r}, not {fmt!r}", "format")
    return fmt


def private_name(filename: str | None, fmt: str) -> str:
    """A safe base name for the private copy (it names the track in messages)."""
    stem = re.sub(r"[^A-Za-z0-9._-]+", "-", Path(filename or "track").stem).strip("-.")[:64]
    suffix = Path(filename or "").suffix.lower()
    if suffix not in (".yaml", ".yml", ".toml") or (fmt == "scg") != (suffix != ".toml"):
        suffix = ".yaml" if fmt == "scg" else ".toml"
    return (stem or "track") + suffix


_CACHE: OrderedDict[str, tuple] = OrderedDict()
CACHE_SIZE = 32


def load_request_track(
    track: str | None = None,
    track_name: str | None = None,
    fmt: str | None = None,
    filename: str | None = None,
    approach: float = DEFAULT_APPROACH,
    validate: bool = True,
):
    """(Track, World) for a request's track text or shipped name; cached per content, so a
    warm worker answers repeated requests without reading and inflating the track again."""
    from collision.world import World
    from experiments.tracks import load_track, parse_track

    if (track is None) == (track_name is None):
        raise RequestError("give exactly one of track (file text) and track_name", "track")
    if track_name is not None:
        files = shipped_track_files()
        if track_name not in files:
            raise RequestError(
                f"track_name: unknown track {track_name!r}; shipped: {', '.join(files)}",
                "track_name",
            )
        key = f"name:{track_name}:{approach}:{validate}"
    else:
        fmt = guard_track_text(track, fmt, filename)
        key = hashlib.sha256(f"{fmt}:{filename}:{approach}:{validate}:{track}".encode())
        key = key.hexdigest()
    if key in _CACHE:
        _CACHE.move_to_end(key)
        return _CACHE[key]
    where = "track_name" if track_name is not None else "track"
    label = track_name if track_name is not None else private_name(filename, fmt)
    with tempfile.TemporaryDirectory(prefix="gateplan-req-") as tmp:
        if track_name is not None:
            path = files[track_name]
        else:
            path = str(Path(tmp) / label)
            Path(path).write_text(track, encoding="utf-8")
        try:
            loaded = load_track(path, approach) if validate else parse_track(path)
        except GateplanError as e:
            raise RequestError([line.replace(path, label) for line in e.lines], where) from None
    loaded = _without_source(loaded, label)
    value = (loaded, World.from_track(loaded))
    _CACHE[key] = value
    while len(_CACHE) > CACHE_SIZE:
        _CACHE.popitem(last=False)
    return value


def _without_source(track, label: str):
    import dataclasses

    if "source" in {f.name for f in dataclasses.fields(track)}:
        return dataclasses.replace(track, source=label)
    return track


def _part(p) -> dict:
    from collision.parts import BoxPart

    if isinstance(p, BoxPart):
        return {
            "kind": "box",
            "name": p.name,
            "center": np.asarray(p.center).tolist(),
            "axes": np.asarray(p.axes).tolist(),
            "half": np.asarray(p.half).tolist(),
        }
    return {
        "kind": "cylinder",
        "name": p.name,
        "xy": np.asarray(p.xy).tolist(),
        "radius": float(p.radius),
        "z_low": float(p.z_low),
        "z_high": float(p.z_high),
    }


def geometry(track) -> dict:
    """What a drawing needs: arena, start, goal, gates and every part, real and inflated."""
    from collision.parts import track_parts

    return {
        "arena": {
            "low": list(map(float, track.arena.low)),
            "high": list(map(float, track.arena.high)),
        },
        "start": list(map(float, track.start_pos)),
        "takeoff": np.asarray(track.takeoff_point, dtype=float).tolist(),
        "goal": None if track.goal is None else list(map(float, track.goal)),
        "order": list(track.order),
        "gates": [
            {
                "id": g.id,
                "center": list(map(float, g.center)),
                "yaw": float(g.yaw),
                "type": g.type_name,
                "one_way": bool(g.one_way),
            }
            for g in track.gates
        ],
        "parts": [_part(p) for p in track_parts(track, inflated=False)],
        "inflated": [_part(p) for p in track_parts(track, inflated=True)],
    }


def validate_op(req: dict) -> dict:
    """The validation summary of a track (the lines `gateplan validate` prints) and its shape."""
    from experiments.tracks.validate import track_summary

    track, _ = load_request_track(
        req.get("track"),
        req.get("track_name"),
        req.get("format"),
        req.get("filename"),
        req.get("approach", DEFAULT_APPROACH),
    )
    return {
        "valid": True,
        "name": track.name,
        "summary": track_summary(track).splitlines(),
        "geometry": geometry(track),
    }


def _settings(model, req: dict):
    fields = {k: v for k, v in req.items() if k in model.model_fields}
    return model.model_validate(fields)


def make_plan(req: dict):
    """The `RacePlan` of a plan request: `gateplan plan`'s pipeline on a cached world."""
    from planners.race import plan_with
    from planners.registry import get_planner, resolve_params
    from planners.settings import PlanSettings

    settings = _settings(PlanSettings, req)
    try:
        spec = get_planner(settings.planner)
    except GateplanError as e:
        raise RequestError(e.lines, "planner") from None
    try:
        resolve_params(spec, settings.params, "request", "params")
    except GateplanError as e:
        raise RequestError(e.lines, "") from None
    track, world = load_request_track(
        req.get("track"),
        req.get("track_name"),
        req.get("format"),
        req.get("filename"),
        settings.approach,
    )
    try:
        return plan_with(track, settings, world), world
    except GateplanError as e:
        raise RequestError(e.lines, "dims" if "--dims" in e.lines[0] else "") from None


def plan_op(req: dict) -> dict:
    """Exactly the JSON `gateplan plan` writes (its `solved` says whether every leg was)."""
    plan, _ = make_plan(req)
    return plan.to_dict()


MAX_SAMPLES = 100_000  # samples of one trajectory answer (t, pos, vel, acc each)
MAX_WAYPOINTS = 50_000  # spline waypoints (path length / max_spacing) one request may cost


def _sample_error(n: int, duration: float, rate: float) -> RequestError:
    fit = max(1.0, (MAX_SAMPLES - 2) / max(duration, 1e-9))
    return RequestError(
        f"rate: {rate:g} Hz over a {duration:.1f} s trajectory is {n} samples, at most "
        f"{MAX_SAMPLES}; ask for rate <= {math.floor(fit * 100) / 100:g} Hz (or a higher v_max)",
        "rate",
    )


def _bounded(plan, settings) -> None:
    """Refuse, before any work, a spline of more waypoints than the cap (the path length over
    max_spacing): its fitting and checking grow with them."""
    length = float(plan.length)
    points = length / settings.max_spacing
    if points > MAX_WAYPOINTS:
        least = length / MAX_WAYPOINTS
        raise RequestError(
            f"max_spacing: {settings.max_spacing:g} m along a {length:.1f} m path is "
            f"{points:.0f} waypoints, at most {MAX_WAYPOINTS}; ask for max_spacing >= "
            f"{math.ceil(least * 1e4) / 1e4:g} m",
            "max_spacing",
        )


def honest(traj, requested: str) -> dict:
    """What ran and how it went: the method made (a racing line that failed falls back to the
    spline and says why), the optimiser's status, and the point-mass lap and lap ratio, with
    `bound_kind` saying whether that lap is a proven lower bound ("bound") or a "reference"."""
    info = traj.info or {}
    made = traj.method
    reason = info.get("fallback")
    return {
        "requested": requested,
        "method": made,
        "fallback": bool(reason) or made != requested,
        "fallback_reason": reason or None,
        "optimiser_status": info.get("status") if made == "time-optimal" else None,
        "bound_lap_s": info.get("point_mass_lap_s"),
        "bound_status": info.get("point_mass_status") or None,
        "bound_kind": info.get("bound_kind") or None,
        "ratio": info.get("ratio"),
    }


def trajectory_op(req: dict) -> dict:
    """The plan plus its verified time-scaled trajectory, sampled at `rate` Hz; refused (422)
    when the answer would pass MAX_SAMPLES samples."""
    from planners.motion.settings import TrajectorySettings
    from planners.motion.trajectory import build_trajectory

    plan, world = make_plan(req)
    out = {"plan": plan.to_dict(), "solved": bool(plan.solved)}
    if not plan.solved:
        out["trajectory"] = None
        out["failure"] = plan.failure
        return out
    settings = _settings(TrajectorySettings, req)
    rate = float(req.get("rate", 50.0))
    _bounded(plan, settings)
    try:
        traj = build_trajectory(plan, world, settings)
    except GateplanError as e:
        raise RequestError(e.lines, "") from None
    n = int(math.floor(traj.duration * rate)) + 2  # the samples and the end point
    if n > MAX_SAMPLES:
        raise _sample_error(n, traj.duration, rate)
    n -= 1
    t = np.minimum(np.arange(n) / rate, traj.duration)
    if t[-1] < traj.duration:
        t = np.append(t, traj.duration)
    pos, vel, acc = traj.states(t)
    out["trajectory"] = {
        **traj.to_dict(),
        **honest(traj, settings.method),
        "optimiser": traj.info,
        "rate": rate,
        "t": t.tolist(),
        "pos": pos.tolist(),
        "vel": vel.tolist(),
        "acc": acc.tolist(),
        "speed_max": float(np.linalg.norm(vel, axis=1).max()),
    }
    return out


def planners_op() -> list[dict]:
    """Every registered planner: description, availability, parameters with types/defaults."""
    from experiments.palette import planner_color
    from planners.registry import all_planners

    out = []
    for spec in all_planners():
        schema = spec.model.model_json_schema().get("properties", {})
        params = []
        for name, p in sorted(spec.params.items()):
            bounds = {
                k: schema.get(name, {}).get(k)
                for k in ("minimum", "exclusiveMinimum", "maximum", "exclusiveMaximum")
            }
            params.append(
                {
                    "name": name,
                    "type": type(p.default).__name__,
                    "default": p.default,
                    "help": p.help,
                    **{k: v for k, v in bounds.items() if v is not None},
                }
            )
        out.append(
            {
                "name": spec.name,
                "color": planner_color(spec.name),
                "description": spec.description,
                "available": spec.available,
                "reason": spec.reason,
                "parameters": params,
            }
        )
    return out


def to_json(value: Any) -> bytes:
    """The answer as JSON bytes, made in the worker: the server passes them on untouched
    (no re-encoding of thousands of waypoints in its event loop)."""
    try:
        return json.dumps(value, allow_nan=False, separators=(",", ":")).encode()
    except ValueError:  # a NaN or infinity somewhere: JSON has none
        return json.dumps(finite(value), separators=(",", ":")).encode()


OPERATIONS = {"validate": validate_op, "plan": plan_op, "trajectory": trajectory_op}


def check_job_op(req: dict) -> int:
    """Read a job's input as its runner will: a comparison's sweep config (every track loaded
    and validated, every planner and parameter resolved) or a race's track and planner; the
    number of runs. Error lines name the config and tracks, not the server's folder."""
    from experiments.bench.config import resolve_config
    from experiments.bench.spec import enumerate_runs
    from experiments.settings import SweepConfig

    folder = Path(req["folder"])

    def clean(lines: list[str]) -> list[str]:
        return [
            line.replace(str(folder / "sweep.toml"), "config").replace(str(folder) + "/", "")
            for line in lines
        ]

    try:
        if req["kind"] == "bench":
            settings = SweepConfig.model_validate(req["settings"], strict=False)
            return len(enumerate_runs(resolve_config(settings, folder / "sweep.toml")))
        from experiments.tracks import load_track
        from planners.registry import get_planner, resolve_params

        try:
            spec = get_planner(req["planner"])
        except GateplanError as e:
            raise RequestError(e.lines, "planner") from None
        resolve_params(spec, req["params"], "request", "params")
        load_track(folder / req["track"], req["approach"])
        return 1
    except RequestError:
        raise
    except GateplanError as e:
        where = "config" if req["kind"] == "bench" else "track"
        raise RequestError(clean(e.lines), where) from None


OPERATIONS["check_job"] = check_job_op
OPERATIONS["planners"] = lambda req: planners_op()  # the workers' registry (with any plugins)
