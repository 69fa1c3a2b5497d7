"""Where numba caches the project's compiled functions, and when a cached copy is still valid.

numba stamps each function's cache with its own source file: the (mtime, size) in older numba,
a hash of the file's content in newer. Two gaps for this project:

- A compiled function's cached machine code holds the code of every compiled callee it calls,
  also from other files: `planners.rrtstar_core.plan_leg` carries the collision kernel. Editing
  `collision/kernel.py` left plan_leg's cache "fresh" and the old kernel in use.
- An (mtime, size) stamp never matches a cache shipped in the wheel (pip does not keep mtimes).

So every function defined in `collision`, `planners` or `experiments` gets one stamp: a hash
over the source of every module of these packages that defines compiled code (any file that
imports numba or `collision.compiled`), the same wherever the packages sit (the build folder
or site-packages). Editing any of them recompiles all; editing other files recompiles nothing.

The cache folder follows numba's own order: `NUMBA_CACHE_DIR` when set, else `__pycache__`
beside the source when writable, else numba's user-wide cache folder. numba's own locators
still serve everything else, and `NUMBA_CACHE_LOCATOR_CLASSES` (numba's override) replaces
this one too. The class is numba-internal API: a numba without it keeps its default locators.
"""

from __future__ import annotations

import functools
import hashlib
import os
import re
from pathlib import Path

PACKAGES = ("collision", "planners", "experiments")  # the project's packages (one distribution)
_ROOT = Path(__file__).resolve().parent.parent  # the folder that holds the three packages
_DEFINES_COMPILED = re.compile(
    rb"^(from numba\b|import numba\b|from collision\.compiled\b)", re.MULTILINE
)


def compiled_sources(root: Path = _ROOT) -> list[Path]:
    """Every module of the project's packages under `root` that defines compiled code."""
    found = []
    for package in PACKAGES:
        for path in sorted((root / package).rglob("*.py")):
            if "__pycache__" not in path.parts and _DEFINES_COMPILED.search(path.read_bytes()):
                found.append(path)
    return found


def source_stamp(root: Path = _ROOT) -> str:
    """sha256 over the relative path and content of each of `compiled_sources(root)`."""
    digest = hashlib.sha256()
    for path in compiled_sources(root):
        digest.update(path.relative_to(root).as_posix().encode() + b"\0")
        digest.update(path.read_bytes() + b"\0")
    return digest.hexdigest()


_stamp = functools.cache(source_stamp)  # once per process, on the first cached function
_WRITABLE: set[str] = set()  # cache folders this process created and wrote a file in


def _ours(py_file: str) -> bool:
    path = Path(py_file).resolve()
    return path.suffix == ".py" and any(path.is_relative_to(_ROOT / p) for p in PACKAGES)


def install() -> bool:
    """Put the project's locator first in numba's list (once); False if this numba has none."""
    try:
        from numba.core import caching, config
        from numba.misc.appdirs import AppDirs

        impl = getattr(caching, "CacheImpl", None) or caching._CacheImpl
        base = caching._CacheLocator
        locators = impl._locator_classes
    except (ImportError, AttributeError):
        return False
    if not all(hasattr(base, a) for a in ("ensure_cache_path", "get_suitable_cache_subpath")):
        return False
    if any(getattr(c, "gateplan", False) for c in locators):
        return True

    class ProjectLocator(base):
        """A cache folder in numba's order, stamped by `source_stamp()`."""

        gateplan = True

        def __init__(self, py_func, py_file: str, cache_path: str) -> None:
            self._py_file = py_file
            self._lineno = py_func.__code__.co_firstlineno
            self._cache_path = cache_path

        def get_cache_path(self) -> str:
            return self._cache_path

        def get_source_stamp(self) -> str:
            return _stamp()

        def get_disambiguator(self) -> str:
            return str(self._lineno)

        @classmethod
        def from_function(cls, py_func, py_file: str):
            if not (os.path.isfile(py_file) and _ours(py_file)):
                return None
            sub = cls.get_suitable_cache_subpath(py_file)
            folders = [os.path.join(config.CACHE_DIR, sub)] if config.CACHE_DIR else []
            folders += [
                os.path.join(os.path.dirname(py_file), "__pycache__"),
                os.path.join(AppDirs(appname="numba", appauthor=False).user_cache_dir, sub),
            ]
            for folder in folders:
                locator = cls(py_func, py_file, folder)
                if folder not in _WRITABLE:  # once a folder: every compiled function asks
                    try:
                        locator.ensure_cache_path()  # creates it and writes a temporary file
                    except OSError:
                        continue
                    _WRITABLE.add(folder)
                return locator
            return None  # numba's own locators try next

    locators.insert(0, ProjectLocator)
    return True
