"""Package maps that load on first use: `import collision` stays cheap, names stay where they live.

A package's `__init__` lists its public names and the modules that hold them; `lazy_attributes`
gives it the module `__getattr__` and `__dir__` (PEP 562) that import a module when one of its
names is first read.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any


def lazy_attributes(
    package: str, names: Mapping[str, str | tuple[str, str]], extra: list[str] | None = None
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """(`__getattr__`, `__dir__`) for `package`: NAME -> "module" or ("module", "attribute")."""
    shown = sorted([*names, *(extra or [])])

    def __getattr__(name: str) -> Any:
        if name not in names:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        where = names[name]
        module, attr = (where, name) if isinstance(where, str) else where
        value = getattr(importlib.import_module(module), attr)
        vars(importlib.import_module(package))[name] = value
        return value

    def __dir__() -> list[str]:
        return shown

    return __getattr__, __dir__
