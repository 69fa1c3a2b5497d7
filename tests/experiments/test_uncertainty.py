"""Races under uncertainty: the track model's bounds from every reader, the policies'
validation, reproducible true tracks, sensing and replanning in flight (a handful of short
flights, module-scoped), the joined trajectory's continuity and the Monte-Carlo command."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import textwrap
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from collision.track import PoseBounds
from collision.world import World
from experiments.cli import main as cli
from experiments.tracks import load_track
from experiments.tracks.validate import policies, validate_track
from experiments.trials import draw_track, summarize, true_track, wilson
from planners.errors import ConfigError, TrackError
from planners.motion.settings import TrajectorySettings
from planners.motion.trajectory import build_trajectory
from planners.race import plan_race
from planners.replan import BLEND_S, JoinedTrajectory, replan_rest, wait_steps
from planners.settings import PlanSettings

ROOT = Path(__file__).resolve().parents[2]


# ---- the model, from every reader ---------------------------------------------------------


def test_lsy_level2_bounds_sensor_range_and_policies():
    t = load_track("lsy-level2")
    g, o = t.uncertainty.gate(0), t.uncertainty.obstacle(3)
    # x, y, z, yaw, roll, pitch: lsy's gate_rpy is read whole (a true gate is tilted)
    assert g == PoseBounds(
        (-0.15, -0.15, -0.1, -0.2, -0.05, -0.1), (0.15, 0.15, 0.1, 0.2, 0.05, 0.1)
    )
    assert o == PoseBounds((-0.15, -0.15, -0.05, 0.0), (0.15, 0.15, 0.05, 0.0))
    assert len(t.uncertainty.gates) == 4 and len(t.uncertainty.obstacles) == 4
    assert t.uncertainty.sensor_range == 0.7
    found = policies(t)
    assert found["nominal"] == [] and found["replan"] == []
    assert any("no free passage after inflation 0.512" in p for p in found["inflate"])


def test_validate_says_which_policies_fly_it(capsys):
    assert cli(["validate", "lsy-level2"]) == 0
    out = capsys.readouterr().out
    assert "policies  nominal, replan; not inflate:" in out


def test_scg_and_native_bounds():
    scg = load_track(str(ROOT / "experiments/tracks/aer1217.yaml"))
    assert scg.uncertainty.obstacle(0) == PoseBounds((-0.2, -0.2, 0.0, 0.0), (0.2, 0.2, 0.0, 0.0))
    assert scg.uncertainty.gate(0).exact
    native = load_track("aer1217")  # margins only: +- obstacle_uncertainty on x, y
    assert native.uncertainty == scg.uncertainty


def test_native_uncertainty_table(tmp_path):
    text = (ROOT / "experiments/tracks/lsy-level0-native.toml").read_text()
    text = text.replace(
        "[uncertainty]\nsensor_range = 0.7\ngate_pos = [0.02, 0.02, 0.0]",
        "[uncertainty]\nsensor_range = 0.5\ngate_pos = [0.1, 0.1, 0.05]\ngate_yaw = 0.2",
    )
    text = text.replace("gate_uncertainty = 0.02\n", "")
    f = tmp_path / "t.toml"
    f.write_text(text)
    t = load_track(str(f))
    assert t.uncertainty.sensor_range == 0.5
    assert t.uncertainty.gate(2) == PoseBounds.symmetric(0.1, 0.1, 0.05, 0.2)
    # follows the bounds: the bars' cover (the offset's length, and the yaw's chord)
    assert t.margins.gate_uncertainty > math.sqrt(0.1**2 + 0.1**2 + 0.05**2)
    f.write_text(text.replace("gate_yaw = 0.2", "gate_yaw = -0.2"))
    with pytest.raises(TrackError, match=r"uncertainty\.gate_yaw: must be >= 0"):
        load_track(str(f))
    f.write_text(text.replace("gate_yaw = 0.2", "gate_spin = 0.2"))
    with pytest.raises(TrackError, match=r"uncertainty\.gate_spin: unknown key"):
        load_track(str(f))


# ---- true tracks ---------------------------------------------------------------------------

_PROBE = textwrap.dedent("""
    from experiments.tracks import load_track
    from experiments.trials import true_track
    t = true_track(load_track("lsy-level2"), 7, 3)
    print(repr([(g.center, g.yaw) for g in t.gates] + [(o.pos, o.height) for o in t.obstacles]))
""")


def test_same_seed_and_trial_same_true_track_in_two_processes():
    env = {"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"}
    outs = [
        subprocess.run(
            [sys.executable, "-c", _PROBE],
            capture_output=True,
            text=True,
            env=env,
            check=True,
            timeout=120,
        ).stdout
        for _ in range(2)
    ]
    assert outs[0] == outs[1] and outs[0].startswith("[((")
    t = true_track(load_track("lsy-level2"), 7, 3)
    assert (
        repr([(g.center, g.yaw) for g in t.gates] + [(o.pos, o.height) for o in t.obstacles])
        == outs[0].strip()
    )


def test_trials_differ_stay_in_bounds_and_are_valid():
    nominal = load_track("lsy-level2")
    a, b = true_track(nominal, 0, 0), true_track(nominal, 0, 1)
    assert a.gates != b.gates
    for t in (a, b):
        assert validate_track(t, uncertainty="nominal") == []
        for g0, g in zip(nominal.gates, t.gates, strict=True):
            d = np.subtract(g.center, g0.center)
            assert np.all(np.abs(d) <= [0.15, 0.15, 0.1]) and abs(g.yaw - g0.yaw) <= 0.2


def test_an_invalid_draw_is_redrawn_deterministically():
    nominal = load_track("lsy-level2")
    # poles that may land anywhere within 1.5 m: many draws put one into a gate's passage
    wide = replace(
        nominal,
        uncertainty=replace(nominal.uncertainty, obstacles=(PoseBounds.symmetric(1.5, 1.5),) * 4),
    )
    bad = [k for k in range(40) if validate_track(draw_track(wide, 0, k), uncertainty="nominal")]
    assert bad, "no invalid first draw among 40 trials: the test needs one"
    k = bad[0]
    t = true_track(wide, 0, k)
    assert validate_track(t, uncertainty="nominal") == []
    assert t == true_track(wide, 0, k) and t != draw_track(wide, 0, k)


def test_wilson_interval():
    assert wilson(0, 0) == (0.0, 1.0)
    lo, hi = wilson(95, 100)
    assert lo == pytest.approx(0.8882, abs=1e-3) and hi == pytest.approx(0.9785, abs=1e-3)
    s = summarize(
        [
            {"success": True, "lap_time_s": 5.0, "failure": ""},
            {"success": False, "lap_time_s": None, "failure": "collided with pole 2 at t=4.20 s"},
        ]
    )
    assert s["success_rate"] == 0.5 and s["failures"] == {"collided with pole 2": 1}


# ---- the joined trajectory -----------------------------------------------------------------


@pytest.fixture(scope="module")
def level0():
    return load_track("lsy-level0")


def _moved_gate(track, index: int, shift: float, dyaw: float):
    g = track.gates[index]
    c = np.asarray(g.center) + shift * g.u
    gates = list(track.gates)
    gates[index] = replace(g, center=tuple(float(x) for x in c), yaw=g.yaw + dyaw)
    return replace(track, gates=tuple(gates))


def test_joined_trajectory_is_continuous(level0):
    nominal = level0.nominal()
    world = World.from_track(nominal)
    plan = plan_race(nominal, world=world)
    old = build_trajectory(plan, world)
    known = _moved_gate(level0, 1, 0.1, 0.1)
    t_plan = 0.5 * old.gate_times[0] + 0.5 * old.gate_times[1]
    res = replan_rest(
        known,
        World.from_track(known.nominal()),
        PlanSettings(),
        TrajectorySettings(),
        old,
        t_plan,
        1,
        0,
    )
    assert res.trajectory is not None and not res.failure
    joined = JoinedTrajectory(old, res.trajectory, t_plan, t_plan + 0.05, 1)
    for t in (joined.t_switch, joined.t_switch + BLEND_S):
        eps = 1e-6
        before, after = joined.states([t - eps, t + eps])[0:3], None
        after = [a[1] for a in before]
        before = [a[0] for a in before]
        for k, (x, y) in enumerate(zip(before, after, strict=True)):
            assert np.linalg.norm(x - y) < (1e-4 if k < 2 else 1e-2), (t, k)
    # the rest passes the moved gate: the new trajectory's gates are the known ones' order rest
    assert joined.gate_ids == tuple(level0.order)


def test_blend_that_cuts_through_a_pole_is_shortened(level0):
    """Two free lines past pole 1 on either side (the new one turns under the pole at speed):
    a 0.3 s blend between them runs the reference through the pole; `free_join` picks a
    shorter blend that stays free, and the join is still continuous."""
    from experiments.flight.sensing import free_join
    from planners.motion.trajectory import fit_trajectory

    world = World.from_track(level0.nominal())
    px, py = level0.obstacles[0].pos
    old = fit_trajectory(
        np.array([[px - 1.2, py + 0.2, 0.9], [px + 0.6, py + 0.2, 0.9]]), (), world
    )
    grid = np.linspace(0.0, old.duration, 500)
    t0 = float(np.interp(px - 0.4, old.states(grid)[0][:, 0], grid))
    (pos,), (vel,), _ = old.states(t0)
    new = fit_trajectory(
        np.array(
            [pos, [px - 0.3, py + 0.1, 0.9], [px - 0.1, py - 0.25, 0.9], [px + 0.6, py - 0.2, 0.9]]
        ),
        (),
        world,
        v_start=float(np.linalg.norm(vel)),
    )

    def free(j):
        pts = j.states(np.arange(j.t_switch, j.t_switch + j.blend, 0.005))[0]
        return not world.segments_collide(pts[:-1], pts[1:]).any()

    assert not free(JoinedTrajectory(old, new, t0, t0, 0))  # the long blend cuts the pole
    joined = free_join(old, new, t0, t0, 0, world)
    assert joined.blend < BLEND_S and free(joined)
    p, v, _ = joined.states([t0 - 1e-6, t0 + 1e-6])
    assert np.linalg.norm(p[0] - p[1]) < 1e-4 and np.linalg.norm(v[0] - v[1]) < 1e-2


# ---- flights -------------------------------------------------------------------------------


def test_moved_gate_replans_in_range_and_the_flight_passes_it(level0):
    from experiments.flight import fly_trajectory
    from experiments.flight.sensing import Replanner
    from experiments.flight.settings import FlightSettings

    truth = _moved_gate(level0, 1, 0.12, 0.15)
    nominal = level0.nominal()
    world = World.from_track(nominal)
    traj = build_trajectory(plan_race(nominal, world=world), world)
    fs = FlightSettings()
    seen_by_planner = []
    rp = Replanner(level0, truth, PlanSettings(), fs.trajectory, fs.ctrl_freq)
    original = rp.sensing.known

    def spy():
        k = original()
        seen_by_planner.append(dict(rp.sensing.seen))
        return k

    rp.sensing.known = spy
    result = fly_trajectory(traj, truth, fs, replanner=rp)
    assert result.success, result.failure
    gate2 = [r for r in result.replans if "gate 2" in r.trigger]
    assert gate2 and gate2[0] is result.replans[0]  # nothing else moved: the first replan
    r = gate2[0]
    rng = level0.uncertainty.sensor_range
    step = fs.v_max / fs.ctrl_freq
    assert rng - step - 0.02 < r.distance_m < rng
    assert r.latency_s > 0 and r.wait_s >= 1 / fs.ctrl_freq and r.legs >= 1
    # the planner never knew a true pose before the drone was in range of it
    states = result.states
    for seen in seen_by_planner:
        for name, t_seen in seen.items():
            kind, num = name.split()
            obj = (
                np.asarray(truth.gate(int(num)).center)
                if kind == "gate"
                else np.array(
                    [*truth.obstacles[int(num) - 1].pos, truth.obstacles[int(num) - 1].height]
                )
            )
            row = states[np.isclose(states.t, t_seen)].iloc[0]
            assert np.hypot(row.x - obj[0], row.y - obj[1]) < rng  # lsy: x, y distance
            prev = states[states.t < t_seen - 1e-9]
            if len(prev):
                p = prev.iloc[-1]
                assert np.hypot(p.x - obj[0], p.y - obj[1]) >= rng
    assert result.to_dict()["replans"][0]["trigger"] == r.trigger


def test_unsolvable_replan_is_a_failed_run_with_its_reason(level0, monkeypatch):
    import experiments.trials as trials
    from experiments.pipeline import race
    from experiments.settings import RaceSettings

    # gate 2 truly stands a little aside, and a pole stands in its opening: once both are
    # seen, no approach point has a free pass through the gate, and the leg cannot be planned
    moved = _moved_gate(level0, 1, 0.05, 0.0)
    centre = moved.gate(2).center
    poles = list(level0.obstacles)
    poles[1] = replace(poles[1], pos=(float(centre[0]), float(centre[1])), height=1.3)
    truth = replace(moved, obstacles=tuple(poles))
    monkeypatch.setattr(trials, "true_track", lambda track, seed, trial, approach: truth)
    result = race(level0, RaceSettings(uncertainty="replan", trial=0))
    assert not result.success
    assert result.failure.startswith("replan: "), result.failure
    assert "after seeing" in result.failure and "pole 2" in result.failure
    assert result.flight.replans[-1].failure.startswith("replan: ")


def test_race_trials_command(tmp_path, capsys):
    out = tmp_path / "mc"
    code = cli(
        ["race", "lsy-level0", "--uncertainty", "nominal", "--trials", "2", "--out", str(out)]
    )
    text = capsys.readouterr().out
    assert "success     " in text and "Wilson" in text
    data = json.loads((out / "trials.json").read_text())
    assert [r["trial"] for r in data["trials"]] == [0, 1]
    assert data["summary"]["trials"] == 2
    assert code == (0 if data["summary"]["successes"] else 4)


def test_inflate_refuses_a_track_only_replan_can_fly():
    from experiments.pipeline import race

    with pytest.raises(TrackError, match="'inflate' cannot fly this track"):
        race(load_track("lsy-level2"), until="plan")
    with pytest.raises(ConfigError, match="uncertainty"):
        from experiments.settings import RaceSettings

        RaceSettings(uncertainty="hope")


# ---- the sweep -----------------------------------------------------------------------------


def _sweep(tmp_path, extra: str) -> Path:
    f = tmp_path / "sweep.toml"
    f.write_text(
        f"[bench]\ntracks = [{str(ROOT / 'experiments/tracks/lsy-level2.toml')!r}]\n"
        f'seeds = 2\niterations = 100\n{extra}\n[[planners]]\nname = "biased-rrtstar"\n'
    )
    return f


def test_sweep_trials_and_policies_are_axes(tmp_path):
    from experiments.bench.config import read_config
    from experiments.bench.spec import enumerate_runs

    config = read_config(
        _sweep(tmp_path, 'fly = true\ntrials = 3\nuncertainty = ["nominal", "replan"]')
    )
    runs = enumerate_runs(config)
    assert len(runs) == 2 * 2 * 3
    assert runs[0].run_id == "lsy-level2__biased-rrtstar__seed0__nominal__trial0"
    assert {(r.uncertainty, r.trial) for r in runs} == {
        (p, k) for p in ("nominal", "replan") for k in range(3)
    }
    assert len({r.fingerprint() for r in runs}) == len(runs)
    with pytest.raises(ConfigError, match="trials are flights: set fly = true"):
        read_config(_sweep(tmp_path, "trials = 3"))
    with pytest.raises(ConfigError, match=r"bench\.uncertainty"):
        read_config(_sweep(tmp_path, 'fly = true\nuncertainty = "guess"'))


def test_unseen_uncertain_gates_are_those_not_yet_seen():
    from experiments.flight.sensing import Sensing, unseen_uncertain

    track = load_track("lsy-level2")
    assert unseen_uncertain(track, track.order) == list(track.order)
    exact = replace(track, uncertainty=replace(track.uncertainty, gates=()))
    assert unseen_uncertain(exact, exact.order) == []
    sensing = Sensing(track, true_track(track, 0, 0, 0.3))
    first = track.gate(track.order[0])
    sensing.observe(np.asarray(first.center, dtype=float), 1.0)
    assert sensing.unseen_uncertain(track.order) == list(track.order[1:])


def test_zones_only_round_uncertain_gates():
    from planners.motion.racing_sensing import correctable_zones

    track = load_track("lsy-level2")
    zones = correctable_zones(track, track.order, 0.05, 8.0, shrink=0.03)
    assert [z.gate_id for z in zones] == list(track.order)
    sensor = track.uncertainty.sensor_range
    assert all(z.radius == pytest.approx(sensor + math.hypot(0.15, 0.15)) for z in zones)
    assert all(0.8 <= z.cap < 4.0 for z in zones)
    slower = correctable_zones(track, track.order, 0.2, 8.0, shrink=0.03)
    assert all(s.cap < z.cap for s, z in zip(slower, zones, strict=True))
    exact = replace(track, uncertainty=replace(track.uncertainty, gates=()))
    assert correctable_zones(exact, exact.order, 0.05, 8.0) == ()


def test_zones_under_a_measured_latency_allow_for_the_whole_replan():
    """A measured replan's latency is what comes before its line (the legs, the spline) and the
    line's wait, not the wait alone (replans took 63-65 ms median against a 50 ms wait): the
    zones allow for both, and are slower than the wait's alone; a fixed latency is taken as set."""
    from experiments.flight.sensing import REPLAN_BEFORE_LINE_S, zone_latency
    from planners.motion.racing_sensing import correctable_zones
    from planners.replan import LINE_WAIT_S

    assert zone_latency("measured") == pytest.approx(LINE_WAIT_S + REPLAN_BEFORE_LINE_S)
    assert REPLAN_BEFORE_LINE_S > 0 and zone_latency(0.05) == 0.05
    track = load_track("lsy-level2")
    wait = correctable_zones(track, track.order, LINE_WAIT_S, 8.0, shrink=0.03)
    measured = correctable_zones(track, track.order, zone_latency("measured"), 8.0, shrink=0.03)
    assert all(m.cap < w.cap for m, w in zip(measured, wait, strict=True))


class _Path:
    """A reference along `f(t)` (positions), as much of a trajectory as the checks below read."""

    v_max = 4.0

    def __init__(self, f, duration: float) -> None:
        self.f, self.duration = f, duration
        self.lap_duration = duration

    def states(self, t):
        p = np.array([self.f(x) for x in np.atleast_1d(t)])
        return p, np.zeros_like(p), np.zeros_like(p)


def _through(gate, turn_after: float | None):
    """Along `gate`'s normal through its centre from 0.4 m before it, crossing its plane at
    t = 1; with `turn_after`, turning back that far past the plane (at t = 1.5)."""
    c, n = np.asarray(gate.center, dtype=float), gate.normal
    if turn_after is None:
        return _Path(lambda t: c + 0.4 * (t - 1.0) * n, 2.0)
    return _Path(lambda t: c + (turn_after - (turn_after + 0.4) * (t - 1.5) ** 2 / 2.25) * n, 3.0)


def test_a_kept_trajectory_goes_through_each_gate_not_only_to_its_plane():
    """A line that turns back at a gate it was planned through at its nominal pose may cross
    the true gate's plane by millimetres; the drone, a few cm behind its reference, then turns
    back short of it (missed: lsy level 2, gate 3). `still_flies` asks for `KEPT_PASS_M` of
    the opening on both sides of the plane."""
    from experiments.flight.sensing import KEPT_PASS_M, still_flies

    track = load_track("lsy-level2").nominal()
    gate = track.gate(track.order[0])
    rest = replace(track, order=(gate.id,))
    world = World.from_track(track)
    assert still_flies(_through(gate, None), 0.0, rest, world)
    assert still_flies(_through(gate, 2 * KEPT_PASS_M), 0.0, rest, world)
    shallow = _through(gate, 0.007)
    assert not still_flies(shallow, 0.0, rest, world)
    from collision.gates import gates_passed

    assert gates_passed(shallow.states(np.linspace(0, 3, 3001))[0], rest) == [gate.id]


def test_the_gates_behind_a_replan_are_those_its_reference_crossed_as_known_now():
    """`gates_behind`: a trajectory's `gate_times` are those of the gates it was planned
    through; a gate seen since 12 cm further on is not behind the reference until it crosses
    that one (0.3 s later at 0.4 m/s), and the replan still goes through it."""
    from experiments.flight.sensing import gates_behind

    track = load_track("lsy-level2").nominal()
    gate = track.gate(track.order[0])
    path = _through(gate, None)  # crosses the nominal plane at t = 1.0
    assert gates_behind(path, 0.9, track) == 0 and gates_behind(path, 1.05, track) == 1
    moved = replace(gate, center=tuple(np.asarray(gate.center) + 0.12 * gate.normal))
    seen = replace(track, gates=tuple(moved if g.id == gate.id else g for g in track.gates))
    assert gates_behind(path, 1.05, seen) == 0 and gates_behind(path, 1.35, seen) == 1


def test_a_late_line_is_waited_for_on_the_old_trajectory_only_while_it_holds():
    """`holds_until`: the old trajectory may fly on while a late line is being made only up to
    the next gate's plane (it may miss the gate's true opening) and only while it is free."""
    from experiments.flight.sensing import holds_until

    track = load_track("lsy-level2").nominal()
    gate = track.gate(track.order[0])
    world = World.from_track(track)
    path = _through(gate, None)  # crosses the plane at t = 1.0, at 0.4 m/s
    assert holds_until(path, 0.0, 0.9, gate.id, track, world)
    assert not holds_until(path, 0.0, 1.1, gate.id, track, world)
    on_path = np.asarray(gate.center) - 0.2 * gate.normal  # a pole where it is at t = 0.5
    pole = replace(track.obstacles[0], pos=(float(on_path[0]), float(on_path[1])))
    blocked = replace(track, obstacles=(pole, *track.obstacles[1:]))
    assert not holds_until(path, 0.0, 0.9, gate.id, blocked, World.from_track(blocked))


def test_a_replan_inside_a_gate_waits_until_past_it_only_while_what_flies_holds():
    """Seen from inside a gate, a replan would fly the spline through it (the line is not
    re-solved there); the current trajectory flies on instead until a control step past the
    gate's plane, where the line is re-solved, if it is free until a replan begun then could
    take over and blend (`Replanner._past_gate`)."""
    from experiments.flight.sensing import Replanner
    from experiments.flight.settings import FlightSettings

    track = load_track("lsy-level2").nominal()
    gate = track.gate(track.order[0])
    fs = FlightSettings()
    rp = Replanner(track, track, PlanSettings(), fs.trajectory, fs.ctrl_freq, latency=0.05)
    path = _through(gate, None)  # crosses the plane at t = 1.0, at 0.4 m/s
    world = World.from_track(track)
    past = rp._past_gate(path, 0.9, 0.95, gate.id, track, world)
    assert past == pytest.approx(1.0 + 1.0 / fs.ctrl_freq, abs=0.01)
    for beyond, holds in ((0.5, True), (0.1, False)):  # a pole that far past the gate
        at = np.asarray(gate.center) + beyond * gate.normal
        pole = replace(track.obstacles[0], pos=(float(at[0]), float(at[1])))
        blocked = replace(track, obstacles=(pole, *track.obstacles[1:]))
        got = rp._past_gate(path, 0.9, 0.95, gate.id, blocked, World.from_track(blocked))
        assert (got is not None) == holds
    c, n = np.asarray(gate.center, dtype=float), gate.normal
    short = _Path(lambda t: c + 0.4 * (min(t, 0.9) - 1.0) * n, 2.0)  # stops short of the plane
    assert rp._past_gate(short, 0.5, 0.6, gate.id, track, world) is None


def test_a_replan_deferred_past_a_gate_plans_nothing_and_sets_no_look_ahead(monkeypatch):
    """Seen from inside a gate, where what flies holds until past it, the replan is deferred
    before anything is planned (a flight computer does not make a spline to drop it); the
    look-ahead of the next replan is still the last planned replan's latency."""
    import experiments.flight.sensing as sensing
    from experiments.flight.settings import FlightSettings

    track = load_track("lsy-level2").nominal()
    gate = track.gate(track.order[0])
    fs = FlightSettings()
    limits = fs.trajectory.model_copy(update={"method": "time-optimal"})
    rp = sensing.Replanner(track, track, PlanSettings(), limits, fs.ctrl_freq, latency=0.05)
    calls = []
    monkeypatch.setattr(sensing, "replan_rest", lambda *a, **k: calls.append(a))
    path = _through(gate, None)  # crosses the plane at t = 1.0; the entry point at t = 0.25
    rp.last_latency_s = 0.07  # a planned replan's, before
    rp.pending = [("pole 2", 0.4)]
    got = rp.step(0.8, "track", path.states(0.8)[0][0], 0.0, path)
    assert got == (None, "") and not calls
    rec = rp.records[-1]
    assert rec.method == "kept" and rec.legs == 0
    assert rec.line_fallback.startswith("inside a gate: the current trajectory flies on")
    assert rp.busy_until == pytest.approx(1.0 + 1.0 / fs.ctrl_freq, abs=0.01)
    assert rp.pending  # still to be planned for, past the gate
    # 0.07 s in control steps, not the deferral's record (the fixed 0.05 s)
    assert rp.ahead_s() == wait_steps(0.07, fs.ctrl_freq) / fs.ctrl_freq > 0.06


def test_a_replan_that_finds_nothing_is_asked_again_while_what_flies_stays_free(
    level0, monkeypatch
):
    """A replan whose legs the planner's budget did not solve is not the flight's end while
    the current trajectory stays free: it flies on and the replan is asked again (a new seed),
    `RETRY_TRIES` times in a row at most; the records say so."""
    import experiments.flight.sensing as sensing
    from experiments.flight.sensing import RETRY_TRIES, Replanner
    from experiments.flight.settings import FlightSettings
    from planners.replan import ReplanResult

    truth = _moved_gate(level0, 1, 0.12, 0.15)
    nominal = level0.nominal()
    world = World.from_track(nominal)
    traj = build_trajectory(plan_race(nominal, world=world), world)
    fs = FlightSettings()
    real = sensing.replan_rest
    fails = [0]

    def flaky(*args, **kwargs):
        if fails[0] > 0:
            fails[0] -= 1
            return ReplanResult(None, 1, "replan: leg 1 (gate 1 -> gate 2) unsolved")
        return real(*args, **kwargs)

    monkeypatch.setattr(sensing, "replan_rest", flaky)
    gate = np.asarray(truth.gate(2).center)
    t_near = float(traj.gate_times[0])  # past gate 1: gate 2 is in range from here on
    pos = traj.states(t_near)[0][0]
    assert np.hypot(*(pos - gate)[:2]) < level0.uncertainty.sensor_range
    for tries, ends in ((1, False), (RETRY_TRIES + 1, True)):
        rp = Replanner(level0, truth, PlanSettings(), fs.trajectory, fs.ctrl_freq, latency=0.05)
        fails[0] = tries
        t, step = t_near, 1.0 / fs.ctrl_freq
        got = rp.step(t, "track", pos, 0.0, traj)
        assert got == (None, "") and rp.pending  # flown on, still to be planned for
        assert rp.records[-1].failure.endswith("the current trajectory flies on, asked again")
        assert rp.records[-1].method == "kept"
        for _ in range(tries):
            t += step
            got = rp.step(t, "track", traj.states(t)[0][0], 0.0, traj)
            if got != (None, ""):
                break
        if ends:
            assert got[0] is None and got[1].startswith("replan: leg 1")
            assert len(rp.records) == RETRY_TRIES + 1
        else:
            assert got[1] == "" and got[0] is not None and not rp.pending
            assert len(rp.records) == 2 and rp.records[-1].failure == ""


def test_a_spline_flown_for_a_line_not_made_asks_for_the_line_again(level0, monkeypatch):
    """Where the racing line was not made and the replan flies the spline, the line is asked
    for again once the spline takes over (`LINE_AGAIN`), `LINE_ASKS` times in a row at most,
    and flies where it is made then."""
    import experiments.flight.sensing as sensing
    from experiments.flight.settings import FlightSettings
    from planners.errors import PlanningError
    from planners.motion import racing_line

    truth = _moved_gate(level0, 1, 0.3, 0.4)
    nominal = level0.nominal()
    world = World.from_track(nominal)
    traj = build_trajectory(plan_race(nominal, world=world), world)
    fs = FlightSettings()
    limits = fs.trajectory.model_copy(update={"method": "time-optimal"})
    real = racing_line.racing_rest

    def no_line(*args, **kwargs):
        raise PlanningError("racing line (in flight): the line cuts a part (made up here)")

    t = float(traj.gate_times[0])  # past gate 1: gate 2 is in range from here on
    monkeypatch.setattr(racing_line, "racing_rest", no_line)
    for asked, again in ((0, True), (sensing.LINE_ASKS, False)):  # splines in a row before
        rp = sensing.Replanner(level0, truth, PlanSettings(), limits, fs.ctrl_freq, latency=0.05)
        rp.line_asks = asked
        new, failure = rp.step(t, "track", traj.states(t)[0][0], 0.0, traj)
        assert not failure and new is not None
        rec = rp.records[-1]
        assert rec.trigger == "gate 2" and rec.method == "spline"
        assert "made up here" in rec.line_fallback
        assert rp.pending == ([(sensing.LINE_AGAIN, 0.0)] if again else [])
    rp = sensing.Replanner(level0, truth, PlanSettings(), limits, fs.ctrl_freq, latency=0.05)
    spline, _ = rp.step(t, "track", traj.states(t)[0][0], 0.0, traj)
    monkeypatch.setattr(racing_line, "racing_rest", real)
    t = rp.busy_until  # once the spline takes over
    new, failure = rp.step(t, "track", spline.states(t)[0][0], 0.0, spline)
    assert not failure and new is not None
    rec = rp.records[-1]
    assert rec.trigger == sensing.LINE_AGAIN and rec.method == "time-optimal"
    assert not rp.pending and rp.line_asks == 0


def test_a_line_done_after_the_wait_takes_over_when_it_is_ready(level0):
    """A line done after the replan's wait (late, or polished after it: `Later`) takes over at
    the first control step it is ready, if it is faster than what flies, or whatever its lap
    when what flies was only held for it; its replan's record says when."""
    from experiments.flight.sensing import Later, Replan, Replanner
    from experiments.flight.settings import FlightSettings

    nominal = level0.nominal()
    world = World.from_track(nominal)
    plan = plan_race(nominal, world=world)
    spline = build_trajectory(plan, world)
    line = build_trajectory(plan, world, TrajectorySettings(method="time-optimal"))
    assert line.lap_duration < spline.lap_duration - 0.1
    fs = FlightSettings()
    rp = Replanner(level0, level0, PlanSettings(), fs.trajectory, fs.ctrl_freq)
    rp.records.append(Replan(0.0, "gate 1", 0.6, 0.05, 0.06, 4))
    start = np.asarray(spline.start, dtype=float)
    rp.later = Later(line, 0.0, 0, world, 0.1)
    assert rp.step(0.08, "track", start, 0.0, spline) == (None, "")  # not ready yet
    joined, why = rp.step(0.1, "track", start, 0.0, spline)
    assert why == "" and joined.new is line and joined.t_switch == pytest.approx(0.1)
    assert rp.records[-1].later_s == pytest.approx(0.1) and rp.later is None
    assert rp.records[-1].to_dict()["later_s"] == pytest.approx(0.1)
    rp.later = Later(spline, 0.0, 0, world, 0.1)  # slower than what flies: not taken
    assert rp.step(0.12, "track", start, 0.0, line) == (None, "")
    rp.later = Later(spline, 0.0, 0, world, 0.1, held=True)  # what flies was only held
    assert rp.step(0.12, "track", start, 0.0, line)[0].new is spline


@pytest.mark.integration
def test_a_replan_race_flies_the_line_slowed_where_unseen_gates_may_be_seen():
    """A minimum-time line through nominal gates crossed openings that were not there (lsy
    level 2: half the trials failed); the first line now races but keeps near each zone's cap
    (the shaping may exceed the point mass's by a little) on the way into an unseen gate."""
    from experiments.flight import racing_options
    from experiments.flight.sensing import zoned_racing
    from experiments.pipeline import race
    from experiments.settings import RaceSettings

    track = load_track("lsy-level2")
    settings = RaceSettings.model_validate(
        {
            "uncertainty": "replan",
            "trial": 0,
            "plan": {"iterations": 300},
            "flight": {"method": "time-optimal", "latency": 0.05},
        }
    )
    traj = race(track, settings, until="trajectory").trajectory
    assert traj.method == "time-optimal"
    zones = zoned_racing(racing_options(), track.nominal(), track.order, 0.05, 8.0).speed_zones
    t = np.linspace(0, traj.lap_duration, 2000)
    p, v, _ = traj.states(t)
    bounds = [0.0, *traj.gate_times]
    for k, z in enumerate(zones):
        inside = np.hypot(p[:, 0] - z.centre[0], p[:, 1] - z.centre[1]) < z.radius
        before = (t > bounds[k]) & (t <= bounds[k + 1])
        assert np.linalg.norm(v[inside & before], axis=1).max() <= 1.15 * z.cap
    # a replan keeps it where it still flies: on the nominal track, not on one whose gates moved
    from experiments.flight.sensing import still_flies

    world = World.from_track(track.nominal())
    assert still_flies(traj, 0.5, track.nominal(), world)
    truth = true_track(track, 0, 0, 0.3)
    assert not still_flies(traj, 0.5, truth, World.from_track(truth.nominal()))


class _Straight:
    """A trajectory along x at 1 m/s (what ShiftedTrajectory needs of its base)."""

    duration, yaw, gate_times = 4.0, 0.0, (2.0,)

    def states(self, t):
        t = np.atleast_1d(t)
        p = np.stack([t, np.zeros_like(t), np.ones_like(t)], axis=1)
        return p, np.tile([1.0, 0.0, 0.0], (len(t), 1)), np.zeros((len(t), 3))


def test_a_shifted_line_crosses_the_true_gate_as_the_nominal_one_and_stays_smooth():
    from experiments.flight.shifted import ShiftedTrajectory

    nominal, true = np.array([2.0, 0.0, 1.0]), np.array([2.0, 0.1, 1.05])
    traj = ShiftedTrajectory(_Straight(), nominal, true, 0.1, 1.0, 1.9, 2.1, 2.5)
    p, v, a = traj.states(np.array([0.5, 2.0]))
    assert np.allclose(p[0], [0.5, 0.0, 1.0]) and np.allclose(p[1], true)
    assert np.allclose(v[1], [math.cos(0.1), math.sin(0.1), 0.0])  # turned with the gate
    t = np.linspace(0.9, 2.6, 3401)
    p, v, a = traj.states(t)
    assert np.allclose(np.gradient(p, t, axis=0)[1:-1], v[1:-1], atol=1e-3)
    assert np.allclose(np.gradient(v, t, axis=0)[1:-1], a[1:-1], atol=2e-2)
    assert np.allclose(traj.states(2.6)[0][0], [2.6, 0.0, 1.0])  # and back onto the line


def test_a_replanned_spline_that_stalls_is_a_replan_failure():
    """A spline through path rows a few mm apart was scaled to a standstill at the cusp
    (6.9e6 s: the flight ran for ever, lsy level 2 trial 18)."""
    from types import SimpleNamespace

    from planners.replan import _stalls

    assert _stalls(SimpleNamespace(duration=6.0, length=8.0, v_max=4.0)) == ""
    assert "stalls" in _stalls(SimpleNamespace(duration=6.9e6, length=2.6, v_max=4.0))


def test_a_replan_keeps_a_free_leg_path_and_lands_clear():
    """A leg with the same ends keeps the path flown while it is free (the line's route and
    repairs carry over); a line braking to rest over a gate's stand is not flown."""
    from types import SimpleNamespace

    from planners.legs import race_legs
    from planners.replan import _lands_on_a_part, _reused

    track = load_track("lsy-level2")
    world = World.from_track(track.nominal())
    leg = race_legs(track, 0.3)[2]
    path = np.array([leg.start, 0.5 * (np.asarray(leg.start) + np.asarray(leg.goal)), leg.goal])
    assert not world.segments_collide(path[:-1], path[1:]).any()
    assert _reused(leg, (path,), world).waypoints is path
    blocked = path.copy()
    blocked[1] = [*track.obstacles[0].pos, 0.5]  # through pole 1
    assert _reused(leg, (blocked,), world) is None
    assert _reused(leg, (path[:2],), world) is None  # other ends
    gate = np.asarray(track.gate(4).center, dtype=float)
    assert _lands_on_a_part(SimpleNamespace(end=gate + [0.05, 0.0, -0.3]), world)
    assert not _lands_on_a_part(SimpleNamespace(end=gate + [1.0, 0.0, 0.0]), world)
