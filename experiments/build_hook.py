"""The wheel ships numba's cache: `build_py` that warms the built packages (`experiments.warm`).

After the sources are copied to the build folder, the warm-up runs there in a fresh interpreter,
so numba writes its cache into the build folder's `__pycache__` folders and the wheel carries it
(listed in its RECORD, so `pip uninstall` removes it); the first `gateplan race` after `pip
install .` then loads compiled code. The cache's stamp is a hash of the sources
(`collision.numba_cache`), so it holds in site-packages too. A failed warm-up prints one warning
and the build goes on (the first run compiles, as without it). Editable installs skip it: their
first run compiles into the checkout's `__pycache__`.

setuptools loads this file by path (`[tool.setuptools.cmdclass]` in pyproject.toml) before the
packages are importable: the standard library and setuptools only.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

from setuptools.command.build_py import build_py as _build_py

PACKAGES = ("collision", "planners", "experiments")  # as collision.numba_cache.PACKAGES
TIMEOUT_S = 900  # far above the ~15 s it takes; only a hung build is cut
# What would send numba's cache elsewhere, or switch compiling off, in the warm-up
_NUMBA_ENV = ("NUMBA_CACHE_DIR", "NUMBA_CACHE_LOCATOR_CLASSES", "NUMBA_DISABLE_JIT")


def cache_files(build_lib: Path) -> list[Path]:
    """numba's index and data files in the packages under `build_lib`."""
    return [p for pkg in PACKAGES for ext in ("nbi", "nbc")
            for p in (build_lib / pkg).rglob(f"__pycache__/*.{ext}")]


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
        proc = subprocess.run([sys.executable, "-m", "experiments.warm"], cwd=build_lib,
                              env=env, capture_output=True, text=True, timeout=TIMEOUT_S)
        failure = "" if proc.returncode == 0 else (
            (proc.stderr.strip().splitlines() or [f"exit {proc.returncode}"])[-1])
    except (OSError, subprocess.SubprocessError) as e:
        failure = str(e)
    if failure:
        print(f"gateplan: warning: numba cache not prebuilt (the first run compiles): {failure}",
              file=sys.stderr, flush=True)
        return False
    print(f"gateplan: numba cache prebuilt ({len(cache_files(build_lib))} files, "
          f"{time.perf_counter() - t0:.0f} s): {proc.stdout.strip()}", flush=True)
    return True


class build_py(_build_py):  # setuptools names its commands so
    """setuptools' build_py, then `prebuild` into the build folder (not for editable installs)."""

    def run(self) -> None:
        super().run()
        if not (getattr(self, "editable_mode", False) or self.dry_run):
            prebuild(Path(self.build_lib))
