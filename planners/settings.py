"""The planning layer's settings, typed once: plan values with defaults and bounds, and the base.

Every entry point (the Python API, the command line, config files, the sweep worker, the
service) validates through these models, so a value means the same everywhere and a wrong one
is the same one-line error everywhere: ``source: key.path: message, got <value>``. The
application layer (``experiments.settings``) builds its flight, sweep and config-file models
from them; nothing here imports ``experiments``.

Numbers are strict: ``"4"`` is not a speed, ``true`` is not a count; ``inf`` and ``nan`` are
refused; counts and budgets have upper limits, so an accepted value either works or is refused
at once (never a sweep of failed runs).
"""

from __future__ import annotations

import contextvars
from typing import Annotated, Any, Literal, TypeVar

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError

from collision.track import DEFAULT_DIMS
from planners.errors import ConfigError
from planners.legs import DEFAULT_APPROACH

__all__ = [
    "SEED_LIMIT",
    "Seed",
    "Iterations",
    "TimeLimit",
    "Approach",
    "Dims",
    "Settings",
    "PlanOptions",
    "PlanSettings",
    "validate",
    "error_lines",
    "short",
    "check_value",
]

SEED_LIMIT = 2**63  # seeds are 0 <= seed < 2**63 (what numpy's SeedSequence and int64 hold)
MAX_ITERATIONS = 10**8  # per leg: hours of planning; beyond it a typo
MAX_TIME_LIMIT = 86400.0  # seconds per leg (a day)
ECHO = 80  # characters of a wrong value echoed in an error
MAX_LINES = 20  # problems shown for one input; then how many more there were

Seed = Annotated[int, Field(ge=0, lt=SEED_LIMIT, description="random seed, 0 <= seed < 2**63")]
Iterations = Annotated[int, Field(ge=1, le=MAX_ITERATIONS, description="iterations per leg")]
TimeLimit = Annotated[float, Field(gt=0, le=MAX_TIME_LIMIT, description="seconds per leg")]
Approach = Annotated[
    float, Field(ge=0.01, le=10.0, description="approach-point distance from a gate centre, m")
]
Dims = Literal[2, 3]


_NESTED: contextvars.ContextVar[bool] = contextvars.ContextVar("settings_nested", default=False)


class Settings(BaseModel):
    """Base of every settings model: strict types, no unknown keys, immutable values."""

    model_config = ConfigDict(
        strict=True, extra="forbid", frozen=True, allow_inf_nan=False, defer_build=True
    )

    def __init__(self, **data: Any) -> None:
        """Built in code (`FlightSettings(v_max=0)`): a wrong value is a `ConfigError` too.

        Pydantic calls this for nested models as well; only the outermost call converts, so
        the problems of a whole file are still listed together.
        """
        token = _NESTED.set(True)
        try:
            super().__init__(**data)
        except ValidationError as e:
            if token.old_value is True:
                raise
            raise ConfigError(error_lines(e, type(self).__name__)) from None
        finally:
            _NESTED.reset(token)


class PlanOptions(Settings):
    """How every leg is planned (the `[plan]` table of a config file)."""

    seed: Seed = 0
    iterations: Iterations | None = Field(
        None,
        description="iteration budget per leg (reproducible); none with no time limit: "
        "the planner's own stopping rule",
    )
    time_limit: TimeLimit | None = Field(None, description="wall-time budget per leg, s")
    approach: Approach = DEFAULT_APPROACH
    dims: Dims = Field(DEFAULT_DIMS, description="3, or 2 = plan in x, y at each leg's height")
    simplify: bool = Field(False, description="shorten each leg's path")


DEFAULT_PLANNER = "biased-rrtstar"


class PlanSettings(PlanOptions):
    """A whole planning request: the planner, its parameter overrides and the options."""

    planner: str = Field(DEFAULT_PLANNER, min_length=1, max_length=200)
    params: dict[str, Any] = Field(
        default_factory=dict, description="parameter overrides (see `gateplan planners`)"
    )


def short(value: Any) -> str:
    """A value as echoed in an error: its repr, cut to ECHO characters."""
    text = repr(value)
    return text if len(text) <= ECHO else text[: ECHO - 3] + "..."


def _loc(parts: tuple) -> str:
    out = ""
    for p in parts:
        if isinstance(p, int):
            out += f"[{p}]"
        else:
            out += f".{p}" if out else str(p)
    return out


def _is_tag(part: Any) -> bool:
    """Pydantic's names for the members of a union in an error location (not user keys)."""
    return isinstance(part, str) and (
        part.startswith(("function-", "constrained-", "list[", "dict[", "literal["))
        or part in ("int", "float", "str", "bool", "none", "is-instance")
    )


_MESSAGES = {"extra_forbidden": "unknown key", "missing": "missing required key"}


def error_lines(
    err: ValidationError, source: str, prefix: str = "", names: dict[str, str] | None = None
) -> list[str]:
    """One `source: key.path: message` line per problem of a pydantic error.

    `prefix` is put before every key (`"plan."`); `names` renames whole keys (`{"seed":
    "--seed"}` for command-line flags). Of a union (`seeds = [..] | count`), only the member
    the value had the shape of speaks; a value of no member's shape is one line.
    """
    items = []
    for e in err.errors(include_url=False):
        tags = [p for p in e["loc"] if _is_tag(p)]
        loc = _loc(tuple(p for p in e["loc"] if not _is_tag(p)))
        items.append((loc, tags[0] if tags else None, e))
    lines = []
    for loc, tag, e in items:
        if tag is not None and e["type"].endswith("_type"):
            others = [
                t
                for lc, t, x in items
                if t not in (None, tag)
                and (lc == loc or lc.startswith(loc + ".") or lc.startswith(loc + "["))
            ]
            if any(
                not x["type"].endswith("_type") or lc != loc for lc, t, x in items if t in others
            ):
                continue  # another member matched the value's shape: its errors are the ones
            if others and tag != min(t for lc, t, x in items if lc == loc and t is not None):
                continue  # no member matched: one line for all of them
            if others:
                kinds = " or ".join(sorted({_kind(t) for lc, t, x in items if lc == loc and t}))
                e = {**e, "msg": f"expected {kinds}"}
        key = (names or {}).get(loc, prefix + loc if loc else prefix.rstrip("."))
        msg = _MESSAGES.get(e["type"], e["msg"])
        if msg.startswith("Value error, "):
            msg = msg[len("Value error, ") :]
        value = e.get("input")
        if e["type"] not in _MESSAGES and not isinstance(value, dict) and "got" not in msg:
            msg = f"{msg}, got {short(value)}"
        lines.append(": ".join(x for x in (source, key, msg) if x))
    lines = list(dict.fromkeys(lines))
    if len(lines) > MAX_LINES:
        more = len(lines) - MAX_LINES
        lines = lines[:MAX_LINES] + [
            ": ".join(x for x in (source, f"... and {more} more problem(s)") if x)
        ]
    return lines


def _kind(tag: str) -> str:
    return {
        "int": "an integer",
        "float": "a number",
        "str": "a string",
        "bool": "true or false",
        "none": "nothing",
    }.get(tag, "a list" if tag.startswith("list[") else tag)


def check_value(kind: Any, value: Any, key: str) -> Any:
    """One value of an annotated type (`RunTimeout`, `Seed`), or a one-line ConfigError naming
    `key` (a flag: `--run-timeout`)."""
    try:
        return TypeAdapter(kind, config=Settings.model_config).validate_python(value)
    except ValidationError as e:
        raise ConfigError(error_lines(e, "", key)) from None


M = TypeVar("M", bound=BaseModel)


def validate(
    model: type[M], data: Any, source: str, prefix: str = "", names: dict[str, str] | None = None
) -> M:
    """`model` from `data`, or a ConfigError with one line per problem."""
    token = _NESTED.set(True)
    try:
        return model.model_validate(data)
    except ValidationError as e:
        raise ConfigError(error_lines(e, source, prefix, names)) from None
    finally:
        _NESTED.reset(token)
