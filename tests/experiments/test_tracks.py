"""Track readers: the native contract's defaults and overrides, the foreign formats'
conventions, and every shipped foreign file loading to the same Track as its native twin."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from collision.track import PREDEFINED_GATE_TYPES, Track
from experiments.tracks import (
    TrackError,
    default_track_path,
    foreign_tracks,
    load_track,
    parse_track,
    shipped_tracks,
)

MINIMAL = """
name = "minimal"
[arena]
low = [-2.0, -2.0, 0.0]
high = [2.0, 2.0, 2.0]
[start]
pos = [-1.5, -1.5, 0.03]
[[gates]]
id = 2
pos = [1.0, 1.0]
yaw = 0.5
[[gates]]
id = 1
pos = [0.0, 0.0]
yaw = 0.0
[[obstacles]]
pos = [-1.0, 1.0]
"""


def write(tmp_path: Path, name: str, text: str) -> str:
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def assert_same_track(a: Track, b: Track, tol: float = 1e-8) -> None:
    """Equal up to `tol` on floats, exactly on everything else; `source` may differ."""

    def walk(x, y, where):
        if dataclasses.is_dataclass(x):
            assert type(x) is type(y), where
            for f in dataclasses.fields(x):
                if f.name != "source":
                    walk(getattr(x, f.name), getattr(y, f.name), f"{where}.{f.name}")
        elif isinstance(x, (tuple, list)):
            assert isinstance(y, (tuple, list)) and len(x) == len(y), where
            for i, (u, v) in enumerate(zip(x, y, strict=True)):
                walk(u, v, f"{where}[{i}]")
        elif isinstance(x, float) or isinstance(y, float):
            assert not isinstance(x, bool) and not isinstance(y, bool), where
            assert x == pytest.approx(y, abs=tol), where
        else:
            assert x == y, where

    walk(a, b, "track")


# ---- shipped files ------------------------------------------------------------------------------


def test_shipped_tracks_are_native_and_include_the_default():
    names = [Path(p).name for p in shipped_tracks()]
    assert "aer1217.toml" in names and Path(default_track_path()).name == "aer1217.toml"
    assert len(names) >= 4
    for path in shipped_tracks():
        assert "[env" not in Path(path).read_text(), path  # no lsy-format file listed
        assert load_track(path).source == path


def test_one_shipped_track_has_16_poles_and_6_gates():
    sizes = [(len(t.obstacles), len(t.gates)) for t in map(load_track, shipped_tracks())]
    assert (16, 6) in sizes


def test_shipped_tracks_exercise_the_contract():
    tracks = [load_track(p) for p in shipped_tracks()]
    gates = [g for t in tracks for g in t.gates]
    assert any(g.type_name == "low" for g in gates)
    assert any(g.one_way for g in gates)
    assert any(len(t.order) > len(set(t.order)) for t in tracks)  # a repeated order
    assert any(t.takeoff_height is not None for t in tracks)
    text = "".join(Path(p).read_text() for p in shipped_tracks())
    assert "pos = [1.5, -1.5, 1.3]" in text  # an explicit centre height


@pytest.mark.parametrize("foreign", foreign_tracks(), ids=lambda p: Path(p).name)
def test_foreign_file_loads_to_the_same_track_as_its_native_twin(foreign):
    track = load_track(foreign)
    twins = [p for p in shipped_tracks() if load_track(p).name == track.name]
    assert len(twins) == 1, f"{foreign} needs exactly one native twin named {track.name!r}"
    assert_same_track(track, load_track(twins[0]))
    assert track.source == foreign


def test_each_foreign_format_has_a_shipped_twin():
    suffixes = {Path(p).suffix for p in foreign_tracks()}
    assert {".yaml", ".toml"} <= suffixes


def test_default_track_matches_the_course_layout():
    t = load_track(default_track_path())
    scg = [((0.5, -2.5), -1.57), ((2.0, -1.5), 0.0), ((0.0, 0.2), 1.57), ((-0.5, 1.5), 0.0)]
    assert [g.id for g in t.gates] == [1, 2, 3, 4] and t.order == (1, 2, 3, 4)
    for g, (xy, psi) in zip(t.gates, scg, strict=True):
        assert g.center == pytest.approx((*xy, 1.0)) and g.type_name == "tall"
        assert g.yaw == pytest.approx(psi + math.pi / 2, abs=1e-8)
    assert [o.pos for o in t.obstacles] == [(1.5, -2.5), (0.5, -1.0), (1.5, 0.0), (-1.0, 0.0)]
    assert all(o.radius == 0.05 and o.height == 1.05 for o in t.obstacles)
    # +-0.2 m on x and y at once: the inflation covers the diagonal (issue 19)
    assert t.margins.obstacle_uncertainty == pytest.approx(math.hypot(0.2, 0.2), abs=1e-6)
    assert t.margins.safety == 0.1
    assert t.start_pos == (-1.0, -3.0, 0.03) and t.goal == (-0.5, 2.0, 1.0)
    assert t.arena.low == (-3.5, -3.5, 0.0) and t.arena.high == (3.5, 3.5, 2.0)


# ---- native: defaults and overrides ----------------------------------------------------------


def test_native_defaults(tmp_path):
    t = load_track(write(tmp_path, "t.toml", MINIMAL))
    assert t.description == "" and t.goal is None and t.start_yaw == 0.0
    assert t.order == (1, 2)  # every gate once, ids ascending
    assert t.takeoff_height is None
    assert t.takeoff_point == pytest.approx([-1.5, -1.5, 1.0])  # first gate's centre height
    assert (t.margins.safety, t.margins.obstacle_uncertainty, t.margins.gate_uncertainty) == (
        0.1,
        0.0,
        0.0,
    )
    for g in t.gates:
        assert g.type_name == "tall" and g.kind == PREDEFINED_GATE_TYPES["tall"]
        assert not g.one_way and g.center[2] == 1.0
    assert t.obstacles[0].radius == 0.05 and t.obstacles[0].height == 1.05
    assert PREDEFINED_GATE_TYPES["low"].center_height == 0.525


def test_native_overrides(tmp_path):
    text = (
        MINIMAL.replace(
            'name = "minimal"',
            """name = "minimal"
description = "d"
order = [1, 2, 1, 2, 2]
takeoff_height = 0.4
[goal]
pos = [0.0, 1.5, 1.0]
[margins]
safety = 0.05
obstacle_uncertainty = 0.2
gate_uncertainty = 0.01
[gate_types.low]
center_height = 0.6
[gate_types.wide]
center_height = 0.9
opening = 0.6
frame_width = 0.04
frame_depth = 0.03
support_radius = 0.02
""",
        )
        .replace("yaw = 0.5", 'yaw = 0.5\ntype = "low"\none_way = true')
        .replace("pos = [0.0, 0.0]\nyaw = 0.0", 'pos = [0.0, 0.0, 1.3]\nyaw = 0.0\ntype = "wide"')
        .replace("pos = [-1.0, 1.0]", "pos = [-1.0, 1.0]\nradius = 0.1\nheight = 2.0")
    )
    t = load_track(write(tmp_path, "t.toml", text))
    assert t.order == (1, 2, 1, 2, 2) and t.description == "d"
    assert t.takeoff_point == pytest.approx([-1.5, -1.5, 0.43])
    assert t.goal == (0.0, 1.5, 1.0)
    # the margins' uncertainties are +- bounds on x and y: the inflation covers their diagonal
    assert (t.margins.safety, t.margins.obstacle_uncertainty, t.margins.gate_uncertainty) == (
        pytest.approx(0.05),
        pytest.approx(math.hypot(0.2, 0.2), abs=1e-6),
        pytest.approx(math.hypot(0.01, 0.01), abs=1e-6),
    )
    low, wide = t.gate(2), t.gate(1)
    assert low.one_way and low.center[2] == 0.6  # redefined: the other sizes stay predefined
    assert low.kind.opening == 0.40 and low.kind.support_radius == 0.05
    assert wide.center == (0.0, 0.0, 1.3)  # pos [x, y, z] overrides the type's height
    assert wide.kind.opening == 0.6 and wide.kind.frame_depth == 0.03
    assert t.obstacles[0].radius == 0.1 and t.obstacles[0].height == 2.0


def test_native_reports_every_problem_at_once(tmp_path):
    text = MINIMAL.replace("yaw = 0.5", "yaw = 'north'\nshape = 1").replace(
        "pos = [-1.0, 1.0]", "pos = [-1.0, 1.0]\nradius = -1.0"
    )
    path = write(tmp_path, "t.toml", text)
    with pytest.raises(TrackError) as e:
        load_track(path)
    problems = e.value.problems
    assert any(f"{path}: gates[0].yaw: expected a number, got 'north'" in p for p in problems)
    assert any(f"{path}: gates[0].shape: unknown key" in p for p in problems)
    assert any(f"{path}: obstacles[0].radius: must be > 0" in p for p in problems)


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda d: str(d / "missing.toml"), "no such file"),
        (lambda d: str(d), "is a directory"),
        (lambda d: write(d, "t.json", "{}"), "unknown track format '.json'"),
        (
            lambda d: (d / "bin.toml").write_bytes(b"\xff\xfe\x00name") and str(d / "bin.toml"),
            "not a text file",
        ),
        (
            lambda d: (d / "bin.yaml").write_bytes(b"\xff\xfe\x00name") and str(d / "bin.yaml"),
            "not a text file",
        ),
    ],
)
def test_unreadable_files_are_one_problem(tmp_path, make, message):
    path = make(tmp_path)
    with pytest.raises(TrackError) as e:
        load_track(path)
    assert len(e.value.problems) == 1 and e.value.problems[0].startswith(f"{path}: ")
    assert message in e.value.problems[0]


# ---- safe-control-gym YAML -------------------------------------------------------------------

SCG = """
quadrotor_config:
  seed: 1337
  task_info:
    stabilization_goal: [0.0, 1.5, 1.0]
    stabilization_goal_tolerance: 0.15
  init_state: {init_x: -1.5, init_y: -1.5, init_z: 0.03, init_psi: 0.3}
  gates:
    [ [0.0, 0.0, 0, 0, 0, 0.4, 0],
      [1.0, 1.0, 0.2, 0, 0, 1.57, 1] ]
  obstacles:
    [ [-1.0, 1.0, 0, 0, 0, 0] ]
  randomized_gates_and_obstacles: RAND
  gates_and_obstacles_randomization_info:
    gates: {distrib: uniform, low: -0.05, high: 0.03}
    obstacles: {distrib: uniform, low: -0.2, high: 0.1}
  constraints:
    - {constraint_form: default_constraint, constrained_variable: input}
    - constraint_form: bounded_constraint
      constrained_variable: state
      active_dims: [0, 2, 4]
      upper_bounds: [2, 2.5, 2]
      lower_bounds: [-2, -2.5, -0.1]
"""


def test_scg_conventions(tmp_path):
    t = load_track(write(tmp_path, "course.yaml", SCG.replace("RAND", "True")))
    assert t.name == "course" and t.order == (1, 2)
    g1, g2 = t.gates
    assert g1.yaw == pytest.approx(0.4 + math.pi / 2)
    # safe-control-gym's bars lie along (cos psi, sin psi): our in-plane axis u.
    assert abs(g1.u @ np.array([math.cos(0.4), math.sin(0.4), 0.0])) == pytest.approx(1.0)
    assert g1.type_name == "tall" and g1.center == (0.0, 0.0, 1.0)
    assert g2.type_name == "low" and g2.center == pytest.approx((1.0, 1.0, 0.725))  # z + 0.525
    assert t.obstacles[0].pos == (-1.0, 1.0)
    assert (t.obstacles[0].radius, t.obstacles[0].height) == (0.05, 1.05)
    assert t.start_pos == (-1.5, -1.5, 0.03) and t.start_yaw == 0.3
    assert t.goal == (0.0, 1.5, 1.0)
    assert t.arena.low == (-2.0, -2.5, 0.0) and t.arena.high == (2.0, 2.5, 2.0)
    # x, y and (safe-control-gym's third draw) yaw within [low, high]: the bars' cover is the
    # xy diagonal plus the yaw's chord at the frame's outer corner
    bars = math.hypot(0.05, 0.05) + 2 * math.sin(0.05 / 2) * math.hypot(0.25, 0.025)
    assert t.margins.gate_uncertainty == pytest.approx(bars, abs=1e-5)
    assert t.margins.obstacle_uncertainty == pytest.approx(math.hypot(0.2, 0.2), abs=1e-6)
    assert t.margins.safety == 0.1


def test_scg_randomization_info_counts_only_when_used(tmp_path):
    t = load_track(write(tmp_path, "course.yaml", SCG.replace("RAND", "False")))
    assert t.margins.gate_uncertainty == 0.0 and t.margins.obstacle_uncertainty == 0.0


def test_scg_arena_from_twelve_state_bounds(tmp_path):
    text = (
        SCG.replace("RAND", "False")
        .replace("      active_dims: [0, 2, 4]\n", "")
        .replace("[2, 2.5, 2]", "[2, 9, 2.5, 9, 2, 9, 1, 1, 1, 9, 9, 9]")
        .replace("[-2, -2.5, -0.1]", "[-2, -9, -2.5, -9, 0.2, -9, -1, -1, -1, -9, -9, -9]")
    )
    t = load_track(write(tmp_path, "c.yaml", text))
    assert t.arena.low == (-2.0, -2.5, 0.2) and t.arena.high == (2.0, 2.5, 2.0)


# ---- lsy_drone_racing TOML -------------------------------------------------------------------

LSY = """
[env]
id = "DroneRacing-v0"
[env.track]
ORDER
[[env.track.gates]]
pos = [0.0, 0.0, 1.2]
rpy = [0.0, 0.0, 0.3]
[[env.track.gates]]
pos = [1.0, 1.0, 0.7]
rpy = [0.0, 0.0, 1.57]
[[env.track.obstacles]]
pos = [-1.0, 1.0, 1.55]
[[env.track.drones]]
pos = [-1.5, -1.5, 0.01]
rpy = [0.0, 0.0, 0.2]
vel = [0, 0, 0]
ang_vel = [0, 0, 0]
[env.track.safety_limits]
pos_limit_low = [-2.0, -1.5, -1e-3]
pos_limit_high = [2.0, 1.5, 2.0]
[env.randomizations.gate_pos]
fn = "uniform"
kwargs = { minval = [-0.05, -0.05, -0.1], maxval = [0.05, 0.05, 0.1] }
[env.randomizations.obstacle_pos]
fn = "uniform"
kwargs = { minval = [-0.15, -0.15, -0.3], maxval = [0.15, 0.15, 0.3] }
[env.randomizations.gate_rpy]
fn = "uniform"
kwargs = { minval = [-0.05, -0.1, -0.2], maxval = [0.05, 0.1, 0.2] }
"""


def test_lsy_conventions(tmp_path):
    # the reader's conventions only: these gates' 0.2 m inflation closes their 0.4 m openings
    t = parse_track(write(tmp_path, "level.toml", LSY.replace("ORDER", "")))
    assert t.name == "level" and t.order == (1, 2)
    g1, g2 = t.gates
    assert g1.center == (0.0, 0.0, 1.2) and g2.center == (1.0, 1.0, 0.7)
    assert g1.yaw == 0.3 and not g1.one_way  # crossed along local +x: yaw = rpy yaw
    k = g1.kind
    assert k.opening == 0.4 and k.opening + 2 * k.frame_width == pytest.approx(0.72)
    o = t.obstacles[0]
    assert o.pos == (-1.0, 1.0) and o.radius == pytest.approx(0.015) and o.height == 1.55
    assert t.start_pos == (-1.5, -1.5, 0.01) and t.start_yaw == 0.2 and t.goal is None
    assert t.arena.low == (-2.0, -1.5, 0.0) and t.arena.high == (2.0, 1.5, 2.0)
    assert t.margins.gate_uncertainty >= math.sqrt(0.1**2 * 3) - 1e-9  # x, y, z at once
    # x, y of obstacle_pos at once (the diagonal); z moves only the top
    assert t.margins.obstacle_uncertainty == pytest.approx(math.hypot(0.15, 0.15), abs=1e-6)


def test_lsy_signed_gate_order(tmp_path):
    t = parse_track(write(tmp_path, "l.toml", LSY.replace("ORDER", "gate_order = [2, -1, 2]")))
    assert t.order == (2, 1, 2)
    assert all(g.one_way for g in t.gates)
    assert t.gate(2).yaw == 1.57
    assert t.gate(1).yaw == pytest.approx(0.3 + math.pi)  # flown backward


def test_lsy_dispatch_is_by_content(tmp_path):
    from experiments.tracks import is_lsy

    assert is_lsy({"env": {}}) and not is_lsy({"name": "x"})
    with pytest.raises(TrackError) as e:
        load_track(write(tmp_path, "l.toml", "[env]\nfreq = 50\n"))
    assert e.value.problems == [f"{tmp_path / 'l.toml'}: env.track: missing required table"]


# ---- wrong types anywhere --------------------------------------------------------------------


def _leaf_paths(d, path=()):
    items = d.items() if isinstance(d, dict) else enumerate(d) if isinstance(d, list) else ()
    for k, v in items:
        yield (*path, k)
        yield from _leaf_paths(v, (*path, k))


def _replaced(data, path, value):
    import copy

    out = copy.deepcopy(data)
    node = out
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = copy.deepcopy(value)
    return out


@pytest.mark.parametrize("name", ["low-loop.toml", "lsy-level0.toml", "aer1217.yaml"])
def test_any_value_of_the_wrong_type_is_a_track_error_never_a_crash(name, tmp_path):
    """Every key of a shipped file, in turn, set to a string, a table, a list of strings, NaN and
    a huge number: the reader (and validate_track) either accept it or raise TrackError."""
    import tomllib

    import yaml

    from experiments.tracks.lsy import read_lsy
    from experiments.tracks.native import read_native
    from experiments.tracks.scg import read_scg
    from experiments.tracks.validate import validate_track

    path = str(Path(default_track_path()).parent / name)
    if name.endswith(".yaml"):
        data = yaml.safe_load(Path(path).read_text())

        def read(d):
            return read_scg("t.yaml", d)
    else:
        data = tomllib.loads(Path(path).read_text())
        reader = read_lsy if "env" in data else read_native

        def read(d):
            return reader("t.toml", d)

    rejected = 0
    for leaf in _leaf_paths(data):
        for value in ("x", {"a": 1}, ["a", "b"], float("nan"), 1e300):
            try:
                validate_track(read(_replaced(data, leaf, value)))
            except TrackError as e:
                assert e.problems and all(p.count(": ") >= 1 for p in e.problems)
                rejected += 1
    assert rejected > 50


def test_the_specification_ships_and_its_example_is_a_track(tmp_path):
    """TRACK_FORMAT.md is package data, and its annotated example is read as it says."""
    import re
    from importlib import resources

    spec = resources.files("experiments.tracks").joinpath("TRACK_FORMAT.md").read_text()
    example = re.search(r"```toml\n(.*?)```", spec, re.S).group(1)
    with pytest.raises(TrackError) as e:  # the example lists four ids in `order`, defines one
        load_track(write(tmp_path, "spec.toml", example))
    assert [p.split(": ", 1)[1] for p in e.value.problems] == [
        f"order: gate id {i} is not defined in [[gates]]" for i in (2, 3, 4)
    ]
    t = load_track(write(tmp_path, "spec.toml", example.replace("[1, 2, 3, 4]", "[1]")))
    assert t.name == "aer1217-course" and t.order == (1,) and t.takeoff_height == 1.0
    assert t.gates[0].kind == PREDEFINED_GATE_TYPES["tall"] and not t.gates[0].one_way
    assert t.margins.safety == 0.10 and t.obstacles[0].height == 1.05
    readme = (Path(__file__).parents[2] / "README.md").read_text()
    assert "experiments/tracks/TRACK_FORMAT.md" in readme
