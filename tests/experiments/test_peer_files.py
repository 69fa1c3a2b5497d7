"""The peers' own files (tests/experiments/peer_files, copies of lsy_drone_racing's and
safe-control-gym's configs): every randomization they declare is read into the track and drawn
per (seed, trial), and what gateplan cannot model is one warning line naming file and key."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from collision.gates import gate_parts
from collision.shapes import BoxPart
from collision.track import PoseBounds
from experiments.tracks import load_track
from experiments.trials import draw_track, true_track

PEERS = Path(__file__).parent / "peer_files"
LEVEL1 = str(PEERS / "lsy_level1.toml")
LEVEL3 = str(PEERS / "lsy_level3.toml")
IROS2 = str(PEERS / "scg_level2.yaml")
IROS3 = str(PEERS / "scg_level3.yaml")
AER = str(PEERS / "scg_getting_started.yaml")


def test_lsy_level1_reads_start_mass_inertia_and_disturbances(capsys):
    t = load_track(LEVEL1)
    u = t.uncertainty
    assert u.exact_objects  # level 1: no gate or obstacle randomization
    assert u.start == PoseBounds((-0.1, -0.1, 0.0, -0.1, -0.1, -0.1), (0.1, 0.1, 0.02) + (0.1,) * 3)
    v = u.vehicle
    assert v.mass == (-0.005, 0.005) and v.inertia == ((-1e-6,) * 3, (1e-6,) * 3)
    assert v.action_noise == 0.001 and v.action_noise_on == "setpoint"
    assert v.force == ((-0.1,) * 3, (0.1,) * 3)
    assert t.warnings == () and "warning" not in capsys.readouterr().err


def test_lsy_level1_trials_differ_and_repeat():
    """Issue 19: 20 trials came out byte-identical. Each trial now draws its own start and
    vehicle; the same (seed, trial) draws the same."""
    t = load_track(LEVEL1)
    draws = [true_track(t, 0, k) for k in range(5)]
    starts = {d.start_pos for d in draws}
    masses = {d.conditions.mass_offset for d in draws}
    assert len(starts) == 5 and len(masses) == 5
    again = true_track(t, 0, 3)
    assert again.start_pos == draws[3].start_pos and again.conditions == draws[3].conditions
    for d in draws:
        assert abs(d.start_pos[0] - t.start_pos[0]) <= 0.1
        assert 0.0 <= d.start_pos[2] - t.start_pos[2] <= 0.02
        assert abs(d.conditions.mass_offset) <= 0.005 and abs(d.conditions.start_roll) <= 0.1


def test_lsy_level3_randomize_is_one_warning_and_the_rest_applies(capsys):
    t = load_track(LEVEL3)
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "env.track.randomize" in err[0] and LEVEL3 in err[0]
    assert err[0].startswith("warning: ")
    assert len(t.warnings) == 1
    g = t.uncertainty.gate(0)
    assert g.largest(4) == 0.05 and g.largest(5) == 0.1  # roll and pitch bounds
    drawn = draw_track(t, 0, 0)
    assert any(x.roll != 0.0 and x.pitch != 0.0 for x in drawn.gates)  # tilted true gates


def test_unmodelled_keys_are_one_warning_each(tmp_path, capsys):
    text = Path(LEVEL1).read_text() + (
        '\n[env.randomizations.drone_color]\nfn = "uniform"\n[env.disturbances.wind]\nfn = "gust"\n'
    )
    f = tmp_path / "level.toml"
    f.write_text(text)
    t = load_track(str(f))
    assert len(t.warnings) == 2
    assert any("env.randomizations.drone_color: not modelled" in w for w in t.warnings)
    assert any("env.disturbances.wind" in w and str(f) in w for w in t.warnings)
    assert capsys.readouterr().err.count("warning:") == 2


def test_scg_gate_yaw_start_inertia_disturbances_and_reseed():
    """safe-control-gym draws a gate's yaw offset from the x/y distribution; IROS level 2
    re-seeds every episode (every trial is trial 0), level 3 does not."""
    l2, l3 = load_track(IROS2), load_track(IROS3)
    assert l2.uncertainty.gate(0).largest(3) == 0.1 and l3.uncertainty.gate(0).largest(3) == 0.15
    assert l3.uncertainty.obstacle(0).largest(3) == 0.0  # a pole's turn is no move
    assert l3.uncertainty.start.largest(2) == 0.02 and l3.uncertainty.start.largest(4) == 0.1
    v = l3.uncertainty.vehicle
    assert v.mass == (-0.01, 0.01) and v.inertia[1] == (1e-6,) * 3
    assert v.action_noise == 0.001 and v.action_noise_on == "thrust"
    assert v.force == ((-0.1,) * 3, (0.1,) * 3)
    assert not l2.uncertainty.per_trial and l3.uncertainty.per_trial
    a, b = true_track(l2, 0, 0), true_track(l2, 0, 7)
    assert a.gates == b.gates and a.conditions == b.conditions  # reseed_on_reset
    c, d = true_track(l3, 0, 0), true_track(l3, 0, 7)
    assert c.gates != d.gates
    assert any(abs(x.yaw - n.yaw) > 1e-6 for x, n in zip(c.gates, l3.gates, strict=True))
    aer = load_track(AER)  # the AER1217 file: gates randomized +-0.1 m and +-0.1 rad too
    assert aer.uncertainty.gate(0).largest(3) == 0.1


def test_lsy_gate_stand_is_their_box():
    """lsy's asset: gate_stand is a box with half-sizes 0.05, 0.05, 0.5, 0.86 m below the
    centre; a cylinder of radius 0.05 missed its corners."""
    t = load_track(LEVEL1)
    g = t.gates[1]
    stand = [p for p in gate_parts(g) if p.name.endswith("support")][0]
    assert isinstance(stand, BoxPart)
    assert np.allclose(stand.half, [0.05, 0.05, 0.5])
    assert np.allclose(stand.center, np.asarray(g.center) - [0.0, 0.0, 0.86])
    corner = np.asarray(g.center) + stand.axes[0] * 0.05 + stand.axes[1] * 0.05
    assert math.hypot(*(corner - g.center)[:2]) == pytest.approx(math.hypot(0.05, 0.05))
