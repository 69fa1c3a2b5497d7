"""`gateplan validate` and `validate_track`: shipped tracks pass, every malformed file in
`bad_tracks/` fails with exit 2 and one line naming its file and the problem, no traceback.

Each corpus file's first line is `# expect: <substring of the message>`.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from collision.track import Gate, Obstacle
from experiments.cli import main
from experiments.tracks import default_track_path, foreign_tracks, load_track, shipped_tracks
from experiments.tracks.validate import track_summary, validate_track

CORPUS = Path(__file__).parent / "bad_tracks"
BAD_FILES = sorted(CORPUS.iterdir())


def expected(path: Path) -> str:
    first = path.read_text().splitlines()[0]
    assert first.startswith("# expect: "), f"{path.name} must start with '# expect: ...'"
    return first.removeprefix("# expect: ")


def test_the_corpus_is_large_and_covers_every_format():
    assert len(BAD_FILES) >= 20
    assert {p.suffix for p in BAD_FILES} == {".toml", ".yaml"}
    assert any(p.name.startswith("lsy-") for p in BAD_FILES)


@pytest.mark.parametrize("path", BAD_FILES, ids=lambda p: p.name)
def test_bad_file_exits_2_naming_file_and_problem(path, capsys):
    code = main(["validate", str(path)])
    out, err = capsys.readouterr()
    assert code == 2
    lines = err.splitlines()
    assert lines and all(f"{path}: " in line for line in lines), err
    assert any(expected(path) in line for line in lines), err
    assert "Traceback" not in err + out
    assert "ok:" not in out


@pytest.mark.parametrize("path", shipped_tracks() + foreign_tracks(), ids=lambda p: Path(p).name)
def test_shipped_track_validates(path, capsys):
    assert validate_track(load_track(path)) == []
    assert main(["validate", path]) == 0
    out, err = capsys.readouterr()
    assert err == "" and f"ok: {path} is valid" in out


def test_validate_without_arguments_checks_the_default_track(capsys):
    assert main(["validate"]) == 0
    out = capsys.readouterr().out
    assert default_track_path() in out and "aer1217-course" in out


def test_several_files_print_good_summaries_and_fail_on_the_bad_one(capsys):
    bad = CORPUS / "duplicate-id.toml"
    assert main(["validate", default_track_path(), str(bad)]) == 2
    out, err = capsys.readouterr()
    assert f"ok: {default_track_path()} is valid" in out
    assert f"{bad}: gates[1].id: duplicate gate id 1" in err


def test_summary_lists_gates_parts_margins_arena_order():
    t = load_track(default_track_path())
    s = track_summary(t)
    assert "aer1217-course" in s and "order     [1, 2, 3, 4]" in s
    assert "24 after inflation (16 boxes, 8 cylinders)" in s  # 4 gates x (4 bars + support) + 4
    assert "x [-3.5, 3.5]  y [-3.5, 3.5]  z [0, 2]" in s
    assert "obstacle_uncertainty 0.282843" in s  # +-0.2 m on x and y: the diagonal
    assert "pole   1  0.383 m across" in s  # safety 0.1 + the diagonal, per object
    forest = load_track(next(p for p in shipped_tracks() if p.endswith("forest.toml")))
    assert "one-way" in track_summary(forest) and "poles     16" in track_summary(forest)


def test_tracks_built_in_code_are_checked_too():
    t = load_track(default_track_path())
    dup = dataclasses.replace(t, gates=t.gates + (dataclasses.replace(t.gates[0]),))
    assert any("duplicate gate id 1" in p for p in validate_track(dup))
    bad_order = dataclasses.replace(t, order=(1, 9))
    assert any("order: gate id 9 is not defined" in p for p in validate_track(bad_order))
    neg = dataclasses.replace(t, obstacles=(Obstacle((0.0, 0.0), -0.1, 1.0),))
    assert any("obstacles[0]" in p for p in validate_track(neg))


def test_a_pole_moved_onto_a_centre_line_blocks_that_gate():
    t = load_track(default_track_path())
    g: Gate = t.gate(3)
    pole = Obstacle((g.center[0] + 0.25 * g.normal[0], g.center[1] + 0.25 * g.normal[1]))
    problems = validate_track(dataclasses.replace(t, obstacles=t.obstacles + (pole,)))
    # the pole's inflated radius (0.35 m) also swallows the approach point 0.3 m out
    assert any("gates[2] (id 3)" in p and "pole 5" in p for p in problems), problems


def test_approach_distance_is_a_parameter():
    t = load_track(default_track_path())
    assert validate_track(t, approach=0.3) == []
    assert any("approach point" in p for p in validate_track(t, approach=5.0))


def _gateplan() -> list[str]:
    exe = shutil.which("gateplan")
    return [exe] if exe else [sys.executable, "-m", "experiments.cli"]


@pytest.mark.integration
def test_console_script_exit_codes_and_no_traceback():
    env = dict(os.environ, PYTHONWARNINGS="ignore")
    bad = [
        str(CORPUS / "syntax-error.toml"),
        str(CORPUS / "bad-yaml.yaml"),
        str(CORPUS / "lsy-nan.toml"),
        "/no/such/track.toml",
        str(CORPUS),
    ]
    r = subprocess.run(
        [*_gateplan(), "validate", *bad], capture_output=True, text=True, env=env, timeout=120
    )
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr + r.stdout
    lines = r.stderr.splitlines()
    assert len(lines) == len(bad), r.stderr
    for path, line in zip(bad, lines, strict=True):
        assert f"{path}: " in line
    ok = subprocess.run(
        [*_gateplan(), "validate", *shipped_tracks()],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert ok.returncode == 0, ok.stderr
    assert ok.stdout.count(" is valid") == len(shipped_tracks())


def _legs(track):
    from planners.legs import approach_points

    prev, legs = track.takeoff_point, []
    for gid in track.order:
        before, after = approach_points(track.gate(gid))
        legs.append((f"gate {gid}", prev, before))
        prev = after
    if track.goal is not None:
        legs.append(("goal", prev, track.goal))
    return legs


@pytest.mark.parametrize("path", shipped_tracks(), ids=lambda p: Path(p).name)
def test_every_leg_of_a_shipped_track_has_a_path(path):
    """Flyable in principle: OMPL's RRTConnect on the exact checker joins takeoff, every gate's
    approach points in order and the goal (the through-gate segments validate_track checked),
    in the world of a policy that can fly the track (inflate's, else the nominal world)."""
    from ompl import geometric as og
    from ompl import util as ou

    from collision import World
    from collision.ompl_checkers import make_space_information

    ou.RNG.setSeed(7)
    ou.setLogLevel(ou.LogLevel.LOG_WARN)
    from experiments.tracks.validate import planned_track

    track = planned_track(load_track(path))  # lsy level 2: its gates close under inflation
    world = World.from_track(track)
    for label, start, goal in _legs(track):
        sp = make_space_information(world)
        pdef = ob_problem(sp, start, goal)
        planner = og.RRTConnect(sp.si)
        planner.setProblemDefinition(pdef)
        planner.setup()
        planner.solve(5.0)
        assert pdef.hasExactSolution(), f"{path}: no path to {label}"
        pts = [sp.point(s) for s in pdef.getSolutionPath().getStates()]
        assert not any(world.segment_collides(a, b) for a, b in zip(pts[:-1], pts[1:], strict=True))
        del planner, pdef, sp


def ob_problem(sp, start, goal):
    from ompl import base as ob

    pdef = ob.ProblemDefinition(sp.si)
    pdef.setStartAndGoalStates(sp.state(start), sp.state(goal))
    return pdef
