"""Fixtures many test modules share (the embedded default track and its World, per module),
and the checker-agreement lines in pytest's terminal summary.

The equivalence tests record one line per track as the `checker_agreement` user property;
user properties travel with each test report, also from xdist workers to the controller, where
these hooks collect them and print them after the run.
"""

from __future__ import annotations

import multiprocessing.process
import subprocess

import pytest

from collision.track import Track
from collision.world import World
from experiments.tracks import default_track_path, load_track


@pytest.fixture(scope="module")
def track() -> Track:
    return load_track(default_track_path())


@pytest.fixture(scope="module")
def world(track: Track) -> World:
    return World.from_track(track)


def pytest_configure(config: pytest.Config) -> None:
    """Compile (or load from numba's cache) everything a default race compiles, once, in the
    controller, before xdist starts its workers (`experiments.warm`, as the wheel's build
    does): on a fresh clone the first compile costs ~10 s of CPU, which every worker and every
    CLI subprocess would otherwise pay again at the same time (and a sweep's short run
    timeouts would count it)."""
    if hasattr(config, "workerinput"):  # an xdist worker: the controller warmed the cache
        return
    from experiments.warm import warm

    warm()


AGREEMENT = "checker_agreement"  # the user property the equivalence tests record
_agreement_lines: list[str] = []


def pytest_runtest_logreport(report: pytest.TestReport) -> None:
    if report.when == "call":
        _agreement_lines.extend(v for k, v in report.user_properties if k == AGREEMENT)


def pytest_terminal_summary(terminalreporter) -> None:
    if _agreement_lines:
        terminalreporter.section("checker agreement (analytic kernel vs FCL)")
        for line in sorted(_agreement_lines):
            terminalreporter.write_line(line)


# Test kinds (`-m unit`, `-m integration`, `-m browser`, `-m slow`). A test is `unit` unless
# marked otherwise: it runs in this process on the library alone. `integration` tests start
# processes, servers, sweeps or PyBullet flights; `browser` tests drive chromium (they are
# integration tests too); `slow` marks the few that take over ~10 s on an idle machine. Whole
# modules of one kind are named here; a module of mixed kinds marks its tests itself.
INTEGRATION_MODULES = (
    "tests/service/",
    "tests/experiments/test_bench_",
    "tests/experiments/test_flight.py",
    "tests/experiments/test_flight_conditions.py",
    "tests/experiments/test_crazyflow.py",
    "tests/experiments/test_race.py",
    "tests/experiments/test_trajectory_axis.py",
    "tests/experiments/test_uncertainty.py",
    "tests/experiments/test_two_processes.py",
    "tests/planners/test_reproducible.py",
    "tests/experiments/test_numba_cache.py",
    "tests/collision/test_kernel_nojit.py",
)
BROWSER_MODULES = ("tests/service/test_browser.py",)
SLOW = (  # over ~10 s on an idle 2-core machine (pytest --durations), by node id prefix
    "tests/service/test_browser.py::",
    "tests/service/test_serve.py::test_jobs_work_as_the_readme_starts_the_server",
    "tests/service/test_jobs.py::test_a_job_survives_a_restart",
    "tests/service/test_jobs.py::test_a_killed_runner",
    "tests/service/test_jobs.py::test_a_comparison_job_runs_to_the_end",
    "tests/service/test_api.py::test_hang_is_504",
    "tests/service/test_schema.py::test_schemathesis",
    "tests/experiments/test_crazyflow.py::test_a_batched_trial_set",
    "tests/experiments/test_crazyflow.py::test_replanning_worlds_advance",
    "tests/service/test_jobs.py::test_a_race_job_flies_in_crazyflow",
    "tests/experiments/test_bench_fairness.py::test_leg0_takes_what_its_congruent_copies_take",
    "tests/experiments/test_bench_failures.py::test_interrupted_sweep_resumes",
    "tests/experiments/test_bench_dask.py::",
)
KINDS = ("unit", "integration", "browser", "slow")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    root = config.rootpath
    for item in items:
        path = item.path.relative_to(root).as_posix()
        if path.startswith(BROWSER_MODULES):
            item.add_marker(pytest.mark.browser)
        if path.startswith(INTEGRATION_MODULES) or item.get_closest_marker("browser"):
            item.add_marker(pytest.mark.integration)
        if not item.get_closest_marker("integration"):
            item.add_marker(pytest.mark.unit)
        if item.nodeid.startswith(SLOW):
            item.add_marker(pytest.mark.slow)


class _StartedAProcess(RuntimeError):
    pass


@pytest.fixture(autouse=True)
def _unit_tests_start_no_process(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch):
    """The `unit` marker is a promise: such a test starts no process (so `-m unit` is fast and
    needs nothing but the library). A unit test that breaks it fails, naming the fix."""
    if request.node.get_closest_marker("unit") is None:
        yield
        return

    def refuse(*args, **kwargs):
        raise _StartedAProcess(
            f"{request.node.nodeid} is a unit test but starts a process: "
            "mark it @pytest.mark.integration (or list its module in tests/conftest.py)"
        )

    monkeypatch.setattr(subprocess.Popen, "_execute_child", refuse)
    monkeypatch.setattr(multiprocessing.process.BaseProcess, "start", refuse)
    yield
