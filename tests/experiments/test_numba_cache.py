"""numba's cache for the project (`collision.numba_cache`): one stamp over every compiled module,
and the cache folder in numba's order (NUMBA_CACHE_DIR, `__pycache__` beside the source, the
user-wide folder). On copies of the packages, in fresh interpreters; the compiled function is
the cheapest there is (`planners.clock.monotonic`)."""

from __future__ import annotations

import json
import os
import pickle
import shutil
import subprocess
import sys
from pathlib import Path

import numba
import pytest
from numba.core.dispatcher import Dispatcher

from collision.numba_cache import PACKAGES, compiled_sources, source_stamp
from experiments.build_hook import WARM_DEPENDENCIES, warm_requirements

ROOT = Path(__file__).resolve().parents[2]

_SCRIPT = """
import json
from experiments.warm import compile_log
with compile_log() as names:
    from planners.clock import monotonic
    monotonic()
print(json.dumps(names))
"""


def _copy(dst: Path) -> Path:
    for pkg in PACKAGES:
        shutil.copytree(ROOT / pkg, dst / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    return dst


def _edit(path: Path) -> str:
    """Append a comment to `path`; returns the old text."""
    text = path.read_text(encoding="utf-8")
    path.write_text(text + "# edited\n", encoding="utf-8")
    return text


def test_the_stamp_follows_every_compiled_module_and_nothing_else(tmp_path):
    root = _copy(tmp_path / "a")
    stamp = source_stamp(root)
    assert source_stamp(_copy(tmp_path / "b")) == stamp  # wherever the packages sit
    for rel in (
        "collision/kernel.py",
        "collision/compiled.py",
        "planners/rrtstar_core.py",
        "planners/motion/timescale.py",
    ):
        old = _edit(root / rel)
        assert source_stamp(root) != stamp, rel
        (root / rel).write_text(old, encoding="utf-8")
    assert source_stamp(root) == stamp
    _edit(root / "planners" / "race.py")  # no compiled code in it
    assert source_stamp(root) == stamp


@pytest.mark.skipif(numba.config.DISABLE_JIT, reason="no compiled functions without the JIT")
def test_every_compiled_function_of_a_race_is_stamped_by_the_project():
    import planners.biased_rrtstar  # noqa: F401 (with the trajectory: every compiled module
    import planners.motion.trajectory  # noqa: F401  a race uses)

    sources = set(compiled_sources())
    found = [
        v
        for name, mod in list(sys.modules.items())
        if name.split(".")[0] in PACKAGES
        for v in vars(mod).values()
        if isinstance(v, Dispatcher)
    ]
    assert len({d.py_func.__module__ for d in found}) >= 6, "the race's compiled modules"
    for d in found:
        assert Path(d.py_func.__code__.co_filename).resolve() in sources, d.py_func
        assert d._cache._impl.locator.get_source_stamp() == source_stamp(), d.py_func


def _run(root: Path, **env: str) -> list[str]:
    base = {
        k: v
        for k, v in os.environ.items()
        if k not in ("NUMBA_CACHE_DIR", "NUMBA_DISABLE_JIT", "XDG_CACHE_HOME")
    }
    proc = subprocess.run(
        [sys.executable, "-c", _SCRIPT],
        cwd=root,
        capture_output=True,
        text=True,
        env={**base, "PYTHONPATH": str(root), "PYTHONDONTWRITEBYTECODE": "1", **env},
    )
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


def _index_stamp(folder: Path) -> str:
    (index,) = folder.glob("clock.monotonic-*.nbi")
    with open(index, "rb") as f:
        assert pickle.load(f) == numba.__version__
        return pickle.loads(f.read())[0]


def test_caches_land_in_numbas_order_and_an_edit_elsewhere_recompiles(tmp_path):
    root = _copy(tmp_path / "pkgs")
    here = root / "planners" / "__pycache__"
    assert _run(root) == ["planners.clock.monotonic"]  # an empty cache compiles
    assert _index_stamp(here) == source_stamp(root)
    assert _run(root) == []  # then loads
    _edit(root / "collision" / "kernel.py")  # another file than clock.py
    assert _run(root) == ["planners.clock.monotonic"]
    assert _index_stamp(here) == source_stamp(root)

    user = tmp_path / "user-cache"  # NUMBA_CACHE_DIR wins over the folder beside the source
    assert _run(root, NUMBA_CACHE_DIR=str(user)) == ["planners.clock.monotonic"]
    (folder,) = user.glob("planners_*")
    assert _index_stamp(folder) == source_stamp(root)

    shutil.rmtree(here)
    here.write_text("not a folder")  # no __pycache__ can be made: numba's user-wide folder
    xdg = tmp_path / "xdg"
    assert _run(root, XDG_CACHE_HOME=str(xdg)) == ["planners.clock.monotonic"]
    assert _run(root, XDG_CACHE_HOME=str(xdg)) == []
    (folder,) = (xdg / "numba").glob("planners_*")
    assert _index_stamp(folder) == source_stamp(root)


def test_a_wheel_build_asks_for_the_warm_ups_imports_in_the_projects_ranges():
    import tomllib

    deps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    wanted = warm_requirements(ROOT / "pyproject.toml")
    assert len(wanted) == len(WARM_DEPENDENCIES) and set(wanted) <= set(deps)


_RACE = """
import json, sys
from experiments.cli import main
from experiments.warm import compile_log
with compile_log() as names:
    code = main(["race", "--no-plots", "--out", sys.argv[1]])
print(json.dumps([code, names]))
"""


@pytest.mark.skipif(numba.config.DISABLE_JIT, reason="nothing compiles without the JIT")
def test_after_the_warm_up_a_default_race_compiles_nothing(tmp_path):
    """pytest_configure ran `experiments.warm` (as the wheel's build does): a fresh `gateplan
    race` loads every compiled function from the cache."""
    proc = subprocess.run(
        [sys.executable, "-c", _RACE, str(tmp_path / "run")],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout.splitlines()[-1]) == [0, []]


def test_the_build_backend_imports_only_the_standard_library_and_setuptools():
    """pip imports `experiments.build_hook` in a build environment holding setuptools alone:
    nothing it (or the package `__init__`s it passes) imports may need a runtime dependency."""
    code = (
        "import sys, json; import experiments.build_hook; "
        "print(json.dumps(sorted({m.split('.')[0] for m in sys.modules})))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    ).stdout
    loaded = set(json.loads(out))
    runtime = {
        "numba",
        "numpy",
        "scipy",
        "pydantic",
        "yaml",
        "pybullet",
        "ompl",
        "fcl",
        "pandas",
        "matplotlib",
        "casadi",
        "fastapi",
        "dask",
        "llvmlite",
    }
    assert not loaded & runtime, sorted(loaded & runtime)


_BARE_WARM = """
import sys
for name in ("pandas", "pybullet", "matplotlib", "casadi", "fastapi", "ompl", "fcl"):
    sys.modules[name] = None  # not in the wheel build's environment
from experiments.warm import warm
warm()
print("warmed")
"""


def test_the_warm_up_runs_with_only_the_build_environments_imports(tmp_path):
    """The wheel build warms in an environment holding `WARM_DEPENDENCIES` only: the racing
    line's limits came from the flight module (pandas, PyBullet), so the warm-up failed at the
    line and the wheel shipped no cache of its kernels (the first `--trajectory time-optimal`
    after `pip install .` compiled 27 of them, 36 s)."""
    proc = subprocess.run(
        [sys.executable, "-c", _BARE_WARM],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.splitlines()[-1] == "warmed"
