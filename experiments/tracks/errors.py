"""One error type for every track reader: a list of problems, each naming file and key."""

from __future__ import annotations

from planners.errors import TrackError

__all__ = ["Problems", "TrackError"]


class Problems:
    """Collects problems for one file so a reader can report all of them at once."""

    def __init__(self, path: str) -> None:
        self.path = path
        self.items: list[str] = []

    def add(self, key: str, message: str) -> None:
        self.items.append(f"{self.path}: {key}: {message}" if key else f"{self.path}: {message}")

    def raise_if_any(self) -> None:
        if self.items:
            raise TrackError(self.items)
