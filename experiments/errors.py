"""Errors a user can act on: the CLI prints their lines and exits with their code, no traceback."""

from __future__ import annotations


class UserError(Exception):
    """A problem with the user's input; `lines` are printed one per line to stderr."""

    exit_code = 2

    def __init__(self, lines: str | list[str], exit_code: int | None = None) -> None:
        self.lines = [lines] if isinstance(lines, str) else list(lines)
        if exit_code is not None:
            self.exit_code = exit_code
        super().__init__("\n".join(self.lines))
