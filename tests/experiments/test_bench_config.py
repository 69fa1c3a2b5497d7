"""The sweep config reader: every mistake is one line naming the file and the key, exit 2."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from experiments.bench.config import ConfigError, read_config
from experiments.bench.spec import enumerate_runs, sweep_fingerprint
from experiments.cli import main
from experiments.tracks import default_track_path

TRACK = default_track_path()


def write(tmp_path: Path, text: str, name: str = "sweep.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def good(extra_bench: str = "", planners: str = "") -> str:
    return f"""
[bench]
tracks = ["{TRACK}"]
seeds = [1, 2]
iterations = 50
{extra_bench}

[[planners]]
label = "star"
name = "ompl-rrtstar"
goal_bias = 0.2

[[planners]]
name = "ompl-rrtconnect"
{planners}
"""


def problems(path: Path) -> list[str]:
    with pytest.raises(ConfigError) as e:
        read_config(path)
    return e.value.lines


def test_a_good_config_reads_and_enumerates_stable_ids(tmp_path):
    cfg = read_config(write(tmp_path, good()))
    assert [p.label for p in cfg.planners] == ["star", "ompl-rrtconnect"]
    assert cfg.planners[0].params == (("goal_bias", 0.2),)
    assert cfg.bench.seed_list == (1, 2) and cfg.bench.iterations == 50
    assert cfg.bench.time_limit is None
    runs = enumerate_runs(cfg)
    assert [r.run_id for r in runs] == [
        "aer1217__star__seed1",
        "aer1217__star__seed2",
        "aer1217__ompl-rrtconnect__seed1",
        "aer1217__ompl-rrtconnect__seed2",
    ]
    again = enumerate_runs(read_config(write(tmp_path, good(), "copy.toml")))
    assert sweep_fingerprint(again) == sweep_fingerprint(runs)
    changed = enumerate_runs(read_config(write(tmp_path, good().replace("50", "60"), "c.toml")))
    assert sweep_fingerprint(changed) != sweep_fingerprint(runs)


def test_seed_count_and_time_budget(tmp_path):
    text = (
        good()
        .replace("seeds = [1, 2]", "seeds = 3")
        .replace("iterations = 50", "time_limit = 0.25\nrun_timeout = 900")
    )
    cfg = read_config(write(tmp_path, text))
    assert cfg.bench.seed_list == (0, 1, 2) and cfg.bench.time_limit == 0.25
    assert cfg.bench.iterations is None
    assert cfg.bench.run_timeout == 900 and enumerate_runs(cfg)[0].timeout == 900
    assert enumerate_runs(cfg, timeout=5)[0].timeout == 5  # --run-timeout wins


def test_shipped_configs_read():
    folder = Path(__file__).resolve().parents[2] / "experiments" / "configs"
    quick = read_config(folder / "quick.toml")
    thorough = read_config(folder / "thorough.toml")
    assert quick.bench.iterations and not quick.bench.fly and len(quick.planners) >= 2
    assert len(thorough.tracks) >= 4 and thorough.bench.fly and len(thorough.planners) >= 6


@pytest.mark.parametrize("name", ["quick.toml", "thorough.toml"])
def test_a_checked_sweep_runs_as_its_file(name):
    """The service's entry (`resolve_config` on the SweepConfig it validated and kept as JSON)
    enumerates the very runs, keys and settings that reading the file does."""
    from experiments.bench.config import resolve_config
    from experiments.settings import SweepConfig

    path = Path(__file__).resolve().parents[2] / "experiments" / "configs" / name
    read = read_config(path)
    kept = json.loads(json.dumps(read.settings.model_dump(mode="json", exclude_unset=True)))
    given = resolve_config(SweepConfig.model_validate(kept, strict=False), path)
    a, b = enumerate_runs(read), enumerate_runs(given)
    assert sweep_fingerprint(a) == sweep_fingerprint(b) and [r.race for r in a] == [
        r.race for r in b
    ]


@pytest.mark.parametrize(
    "edit, key",
    [
        (lambda t: t.replace("iterations = 50", "iterations = 50\nspeed = 3"), "bench.speed"),
        (lambda t: t + "\n[extra]\nx = 1\n", "extra"),
        (lambda t: t.replace('name = "ompl-rrtconnect"', 'name = "ompl-nope"'), "planners[1].name"),
        (lambda t: t.replace("goal_bias = 0.2", "goal_bais = 0.2"), "planners[0].goal_bais"),
        (lambda t: t.replace("goal_bias = 0.2", 'goal_bias = "high"'), "planners[0].goal_bias"),
        (lambda t: t.replace("seeds = [1, 2]", "seeds = [1, 1]"), "bench.seeds"),
        (lambda t: t.replace("seeds = [1, 2]", "seeds = 0"), "bench.seeds"),
        (lambda t: t.replace("iterations = 50", ""), "bench"),
        (lambda t: t.replace("iterations = 50", "iterations = 2.5"), "bench.iterations"),
        (lambda t: t.replace('label = "star"', 'label = "ompl-rrtconnect"'), "planners[1].label"),
        (lambda t: t + "\n[flight]\nwarp = 9\n", "flight.warp"),
        (lambda t: t.replace("iterations = 50", "iterations = 50\ndims = 4"), "bench.dims"),
        (
            lambda t: t.replace("iterations = 50", "iterations = 50\nrun_timeout = -1"),
            "bench.run_timeout",
        ),
        (
            lambda t: t.replace("iterations = 50", 'iterations = 50\nplugins = ["no_such_mod"]'),
            "bench.plugins[0]",
        ),
    ],
)
def test_each_mistake_is_one_line_naming_file_and_key(tmp_path, edit, key):
    path = write(tmp_path, edit(good()))
    lines = problems(path)
    assert len(lines) == 1, lines
    assert lines[0].startswith(f"{path}: {key}: "), lines


def test_tracks_resolve_against_config_folder_and_cwd(tmp_path, monkeypatch):
    sub = tmp_path / "configs"
    (sub / "tracks").mkdir(parents=True)
    (sub / "tracks" / "a.toml").write_text(Path(TRACK).read_text())
    other = tmp_path / "elsewhere"
    (other / "mine").mkdir(parents=True)
    (other / "mine" / "b.toml").write_text(Path(TRACK).read_text())
    monkeypatch.chdir(other)
    text = good().replace(f'tracks = ["{TRACK}"]', 'tracks = ["tracks/*.toml", "mine/b.toml"]')
    cfg = read_config(write(sub, text))
    assert [Path(t).name for t in cfg.tracks] == ["a.toml", "b.toml"]


def test_a_glob_matching_nothing_is_a_clear_error(tmp_path):
    path = write(tmp_path, good().replace(f'tracks = ["{TRACK}"]', 'tracks = ["nowhere/*.toml"]'))
    (line,) = problems(path)
    assert line.startswith(f"{path}: bench.tracks[0]: 'nowhere/*.toml' matches no file")
    assert str(tmp_path) in line and os.getcwd() in line


def test_a_broken_track_names_the_track_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\n[arena]\nlow = [0, 0, 0]\n')
    lines = problems(write(tmp_path, good().replace(TRACK, str(bad))))
    assert lines and all(ln.startswith(str(bad)) for ln in lines)


def test_cli_prints_one_line_and_exits_2(tmp_path, capsys):
    path = write(tmp_path, good().replace("goal_bias", "goal_bais"))
    assert main(["bench", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert err[0].startswith(
        f"gateplan bench: {path}: planners[0].goal_bais: unknown parameter "
        "of 'ompl-rrtstar' (known: "
    )
    assert "goal_bias" in err[0]
    assert not (tmp_path / "out").exists()


def test_a_run_is_an_id_and_its_race_settings_checked_once(tmp_path):
    """The sweep hands each run's `RaceSettings` whole to the worker's `race()` call: the
    spec's JSON (a run's own process, a Dask worker) gives back the same settings, and what
    was never set keeps following its defaults."""
    from experiments.bench.spec import RunSpec
    from experiments.settings import RaceSettings

    cfg = read_config(write(tmp_path, good()))
    runs = enumerate_runs(cfg)
    for run in runs:
        assert isinstance(run.race, RaceSettings)
        assert run.race.plan.seed == run.seed and run.race.plan.iterations == cfg.bench.iterations
        back = RunSpec.from_dict(json.loads(json.dumps(run.to_dict())))
        assert back == run and back.fingerprint() == run.fingerprint()
        assert "ctrl_freq" not in run.to_dict()["race"].get("flight", {})
    assert len({r.fingerprint() for r in runs}) == len(runs)
