"""Planners that misbehave on purpose, for the sweep's failure tests.

Not a test module: importing it into the pytest process would put `test-abort` among the
registered planners that other tests iterate over, so only sweep workers import it.

A sweep imports this module in every worker because the config says so:
    [bench]
    plugins = ["tests.experiments.plugin_planners"]
(or GATEPLAN_PLUGINS=tests.experiments.plugin_planners). Importing it registers
`test-abort` (os.abort() on leg `crash_leg`: SIGABRT, like a segfaulting planner), `test-hang`
(never returns on leg `crash_leg`), `test-raise` (raises on leg `crash_leg`) and `test-slow`
(ompl-rrtconnect after a pause, so a sweep lasts long enough to be interrupted). On other legs
each one plans with ompl-rrtconnect.
"""

from __future__ import annotations

import os
import time

from planners.registry import PlannerSpec, get_planner, register


def _delegate(problem, params):
    spec = get_planner("ompl-rrtconnect")
    base = dict(spec.defaults)
    return spec.solve(problem, base)


def _abort(problem, params):
    if problem.leg.index == params["crash_leg"]:
        os.abort()
    return _delegate(problem, params)


def _hang(problem, params):
    if problem.leg.index == params["crash_leg"]:
        time.sleep(3600)
    return _delegate(problem, params)


def _raise(problem, params):
    if problem.leg.index == params["crash_leg"]:
        raise RuntimeError("planner blew up on purpose")
    return _delegate(problem, params)


def _slow(problem, params):
    time.sleep(params["pause_s"])
    return _delegate(problem, params)


register(PlannerSpec("test-abort", "calls os.abort() on one leg", {"crash_leg": 1}, _abort))
register(PlannerSpec("test-hang", "never returns on one leg", {"crash_leg": 1}, _hang))
register(PlannerSpec("test-raise", "raises on one leg", {"crash_leg": 1}, _raise))
register(PlannerSpec("test-slow", "rrtconnect after a pause per leg", {"pause_s": 0.1}, _slow))
