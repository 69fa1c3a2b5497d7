"""The wheel ships numba's cache: setuptools' build backend, warming the built packages.

`build_py` copies the sources to the build folder as setuptools does, then runs the warm-up
(`experiments.warm`) there in a fresh interpreter, so numba writes its cache into the build
folder's `__pycache__` and the wheel carries it (listed in its RECORD: `pip uninstall` removes
it). The first `gateplan race` after `pip install .` then loads compiled code; the cache's stamp
is a hash of the sources (`collision.numba_cache`), so it holds in site-packages too. A failed
warm-up prints one warning and the build goes on (the first run then compiles, as without it).

As the backend (`build-backend`, `backend-path = ["."]` in pyproject.toml) this module is
setuptools' `build_meta`, except that a wheel build also asks for what the warm-up imports
(`WARM_DEPENDENCIES`, in the ranges of `[project.dependencies]`): sdists and editable
installs do not install them, and editable installs skip the warm-up (their first run
compiles into the checkout's `__pycache__`). It runs in the bare build environment: the
standard library and setuptools only.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
import tomllib
from pathlib import Path

from setuptools import build_meta
from setuptools.build_meta import (  # noqa: F401 (the other hooks, as setuptools has them)
    build_editable,
    build_sdist,
    build_wheel,
    get_requires_for_build_editable,
    get_requires_for_build_sdist,
    prepare_metadata_for_build_editable,
    prepare_metadata_for_build_wheel,
)
from setuptools.command.build_py import build_py as _build_py

PACKAGES = ("collision", "planners", "experiments")  # as collision.numba_cache.PACKAGES
WARM_DEPENDENCIES = ("numba", "numpy", "scipy", "pydantic", "pyyaml")  # what warm() imports
TIMEOUT_S = 900  # far above the ~15 s it takes; only a hung build is cut
# What would send numba's cache elsewhere, or switch compiling off, in the warm-up
_NUMBA_ENV = ("NUMBA_CACHE_DIR", "NUMBA_CACHE_LOCATOR_CLASSES", "NUMBA_DISABLE_JIT")


def warm_requirements(pyproject: Path) -> list[str]:
    """The `WARM_DEPENDENCIES` entries of `pyproject`'s `[project.dependencies]`."""
    deps = tomllib.loads(pyproject.read_text(encoding="utf-8"))["project"]["dependencies"]
    return [d for d in deps if re.match(r"[A-Za-z0-9_.-]+", d).group().lower() in WARM_DEPENDENCIES]


def get_requires_for_build_wheel(config_settings: dict | None = None) -> list[str]:
    """setuptools' requirements and the warm-up's (hooks run in the project's root folder)."""
    return [
        *build_meta.get_requires_for_build_wheel(config_settings),
        *warm_requirements(Path("pyproject.toml")),
    ]


def cache_files(build_lib: Path) -> list[Path]:
    """numba's index and data files in the packages under `build_lib`."""
    return [
        p
        for pkg in PACKAGES
        for ext in ("nbi", "nbc")
        for p in (build_lib / pkg).rglob(f"__pycache__/*.{ext}")
    ]


def prebuild(build_lib: Path) -> bool:
    """Warm numba's cache inside `build_lib` (stale files of an earlier build removed first);
    False, after one warning line on stderr, if the warm-up failed."""
    for stale in cache_files(build_lib):
        stale.unlink()
    env = {k: v for k, v in os.environ.items() if k not in _NUMBA_ENV}
    # prepend: the isolated build environment reaches its packages through PYTHONPATH too
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(build_lib), env.get("PYTHONPATH")]))
    env["PYTHONDONTWRITEBYTECODE"] = "1"  # pip compiles the .pyc files at install
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(
            [sys.executable, "-m", "experiments.warm"],
            cwd=build_lib,
            env=env,
            capture_output=True,
            text=True,
            timeout=TIMEOUT_S,
        )
        failure = (
            ""
            if proc.returncode == 0
            else ((proc.stderr.strip().splitlines() or [f"exit {proc.returncode}"])[-1])
        )
    except (OSError, subprocess.SubprocessError) as e:
        failure = str(e)
    if failure:
        print(
            f"gateplan: warning: numba cache not prebuilt (the first run compiles): {failure}",
            file=sys.stderr,
            flush=True,
        )
        return False
    print(
        f"gateplan: numba cache prebuilt ({len(cache_files(build_lib))} files, "
        f"{time.perf_counter() - t0:.0f} s): {proc.stdout.strip()}",
        flush=True,
    )
    return True


class build_py(_build_py):  # setuptools' command name (`[tool.setuptools.cmdclass]`)
    """setuptools' build_py, then `prebuild` into the build folder (not for editable installs)."""

    def run(self) -> None:
        super().run()
        if not (getattr(self, "editable_mode", False) or self.dry_run):
            prebuild(Path(self.build_lib))
