"""Fixtures many test modules share (the embedded default track and its World, per module),
and the checker-agreement lines in pytest's terminal summary.

The equivalence tests record one line per track as the `checker_agreement` user property;
user properties travel with each test report, also from xdist workers to the controller, where
these hooks collect them and print them after the run.
"""

from __future__ import annotations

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
