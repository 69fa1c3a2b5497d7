"""Names safe in a file or folder name, made the one way (run folders, sweep run ids, plots)."""

from __future__ import annotations

import re

_UNSAFE = re.compile(r"[^A-Za-z0-9._+-]+")


def slug(text: str, empty: str = "x") -> str:
    """`text` with every run of other characters than letters, digits and ``._+-`` made one
    ``-``, without leading or trailing ``-``/``.``; `empty` when nothing is left."""
    return _UNSAFE.sub("-", str(text)).strip("-.") or empty
