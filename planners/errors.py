"""Every error gateplan raises on purpose, in one module: the library's exception types.

They live at the bottom of the layers (``planners`` is imported by ``experiments``, never the
reverse; ``collision`` raises only ``ValueError`` for impossible geometry), so the library, the
command line and the service all raise and catch the same types. Each carries ``lines``: one
line per problem, already naming the file and key (``file: key: message``). The library never
exits; exit codes belong to the command line (``experiments.cli``), HTTP status codes to the
service.
"""

from __future__ import annotations

__all__ = [
    "GateplanError",
    "InputError",
    "TrackError",
    "ConfigError",
    "UnknownPlanner",
    "OutputError",
    "PlanningError",
    "FlightError",
    "Interrupted",
]


class GateplanError(Exception):
    """Base of every deliberate gateplan error; ``lines`` are what a user is shown."""

    def __init__(self, lines: str | list[str]) -> None:
        self.lines = [lines] if isinstance(lines, str) else list(lines)
        super().__init__("\n".join(self.lines))


class InputError(GateplanError):
    """The user's input (argument, setting, config or track) cannot be used."""


class TrackError(InputError):
    """A track file or text could not be used; ``problems`` holds one line per problem."""

    def __init__(self, problems: str | list[str]) -> None:
        super().__init__(problems)
        self.problems = list(self.lines)


class ConfigError(InputError):
    """A settings or sweep config value is wrong; each line names the file and the key."""


class UnknownPlanner(InputError):
    """A planner name that is not registered (or not usable in this build)."""


class OutputError(GateplanError):
    """An output cannot be written (exists and --force not given, not writable, locked)."""


class PlanningError(GateplanError):
    """A leg could not be planned within its budget, or a plan cannot be made into motion."""


class FlightError(GateplanError):
    """A flight could not be carried out, or its trajectory cannot be made collision-free."""


class Interrupted(GateplanError):
    """The user stopped the work (Ctrl-C); what finished is kept."""
