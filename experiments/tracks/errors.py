"""One error type for every track reader: a list of problems, each naming file and key."""

from __future__ import annotations

from experiments.safe_parse import cut
from planners.errors import TrackError

__all__ = ["TrackError", "Problems", "MAX_PROBLEMS"]

MAX_PROBLEMS = 20  # lines reported for one file; a fuzzed file must not flood the terminal
KEY_SHOWN, MESSAGE_SHOWN = 80, 240  # characters of one problem's key and message


class Problems:
    """Collects problems for one file so a reader can report all of them at once (the first
    `MAX_PROBLEMS`, then a count of the rest)."""

    def __init__(self, path: str) -> None:
        self.path = path
        self.items: list[str] = []
        self.more = 0
        self.warnings: list[str] = []  # declared, read, not modelled: one line each

    def warn(self, key: str, message: str) -> None:
        """A key the file declares that gateplan reads but cannot model (not an error)."""
        line = f"{self.path}: {key}: {cut(message, MESSAGE_SHOWN)}"
        if line not in self.warnings and len(self.warnings) < MAX_PROBLEMS:
            self.warnings.append(line)

    def add(self, key: str, message: str) -> None:
        if len(self.items) >= MAX_PROBLEMS:
            self.more += 1
            return
        if len(key) > KEY_SHOWN:  # keys are the file's own text: keep the (telling) end
            key = "..." + key[3 - KEY_SHOWN :]
        message = cut(message, MESSAGE_SHOWN)
        self.items.append(f"{self.path}: {key}: {message}" if key else f"{self.path}: {message}")

    def lines(self) -> list[str]:
        """The problems as shown: the first `MAX_PROBLEMS`, then how many more there were."""
        more = [f"{self.path}: ... and {self.more} more problem(s)"] if self.more else []
        return self.items + more

    def raise_if_any(self) -> None:
        if self.items:
            raise TrackError(self.lines())
