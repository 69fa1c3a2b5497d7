"""The settings layer: one definition, the same one-line errors from every entry point, before
any work; the README's config and script as written; plugins explicit; --version."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from experiments.bench.config import read_config
from experiments.cli import main
from experiments.flight.settings import FlightSettings
from experiments.settings import PlanSettings, RunConfig, SweepConfig, TrajectorySettings
from experiments.tracks import default_track_path, load_track
from planners.errors import ConfigError, InputError

ROOT = Path(__file__).resolve().parents[2]
README = (ROOT / "README.md").read_text(encoding="utf-8")
PLANNERS_PAGE = (ROOT / "planners" / "README.md").read_text(encoding="utf-8")  # config files
BENCH_PAGE = (ROOT / "experiments" / "bench" / "README.md").read_text(encoding="utf-8")
TRACK = default_track_path()


def _cli() -> list[str]:
    exe = shutil.which("gateplan")
    return [exe] if exe else [sys.executable, "-m", "experiments.cli"]


def run_cli(args: list[str], cwd: Path | None = None) -> subprocess.CompletedProcess:
    env = {
        "PYTHONPATH": str(ROOT),
        "PATH": "/usr/bin:/bin",
        "HOME": str(cwd or ROOT),
        "MPLBACKEND": "Agg",
    }
    return subprocess.run(
        _cli() + args,
        capture_output=True,
        text=True,
        cwd=cwd or ROOT,
        env={**__import__("os").environ, **env},
        timeout=60,
    )


def one_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


# ---- the README's config with plan, fly and race --------------------------------------------


def readme_config() -> str:
    block = re.search(r"A config file \(`--config`.*?```toml\n(.*?)```", PLANNERS_PAGE, re.S)
    assert block and "[flight]" in block.group(1) and "[planner]" in block.group(1)
    return block.group(1)


@pytest.fixture(scope="module")
def readme_cfg(tmp_path_factory) -> Path:
    p = tmp_path_factory.mktemp("cfg") / "readme.toml"
    p.write_text(readme_config())
    return p


@pytest.mark.parametrize("command", ["plan", "fly", "race"])
def test_readme_config_works_with_plan_fly_and_race(command, readme_cfg, tmp_path, capsys):
    args = [command, TRACK, "--config", str(readme_cfg), "--iterations", "300"]
    if command == "race":
        args += ["--out", str(tmp_path / "run"), "--no-plots"]
    if command == "plan":
        args += ["--out", str(tmp_path / "plan.json")]
    assert main(args) == 0, capsys.readouterr().err
    err = capsys.readouterr().err
    # no problem reported; race's stage lines (indented) go to stderr as each stage ends
    assert (
        all(line.startswith("  ") for line in err.splitlines()) if command == "race" else err == ""
    ), err


def test_readme_config_reads_into_the_settings():
    cfg = RunConfig.model_validate(__import__("tomllib").loads(readme_config()))
    assert cfg.planner.name == "ompl-rrtstar" and cfg.planner.params == {
        "range": 0.4,
        "goal_bias": 0.2,
    }
    assert cfg.flight.v_max == 4.0 and cfg.plan.seed == 3


# ---- one clean line for every bad value, from every command, before any work --------------

BAD_CONFIGS = [
    ("[plan]\ndims = 5\n", "plan.dims"),
    ("[plan]\nseed = -1\n", "plan.seed"),
    ("[plan]\nseed = 9223372036854775807\niterations = 100000000000000000000\n", "plan.iterations"),
    ("[plan]\ntime_limit = inf\n", "plan.time_limit"),
    ('[plan]\napproach = "far"\n', "plan.approach"),
    ('[planner]\nname = "ompl-rrt"\ngoal_bias = 1.5\n', "planner.goal_bias"),
    ('[planner]\nname = "ompl-rrt"\nrange = -1\n', "planner.range"),
    ('[planner]\nname = "biased-rrtstar"\nrange = 0\n', "planner.range"),
    ('[planner]\nname = "biased-rrtstar"\ninformed = "yes"\n', "planner.informed"),
    ('[planner]\nname = "nope"\n', "planner.name"),
    ('[flight]\nv_max = "fast"\n', "flight.v_max"),
    ("[flight]\nctrl_freq = 7\n", "flight.ctrl_freq"),
    ("[flihgt]\nv_max = 1\n", "flihgt"),
]


@pytest.mark.parametrize("command", ["plan", "fly", "race"])
@pytest.mark.parametrize("text, key", BAD_CONFIGS)
def test_bad_config_is_one_line_from_every_command(command, text, key, tmp_path, capsys):
    cfg = tmp_path / "bad.toml"
    cfg.write_text(text)
    out = tmp_path / "never"
    args = [command, TRACK, "--config", str(cfg)] + (
        ["--out", str(out)] if command != "fly" else []
    )
    assert main(args) == 2
    line = one_line(capsys)
    assert f"{cfg}: {key}: " in line, line
    assert not out.exists()


BAD_FLAGS = [
    (["--seed", "-5"], "--seed"),
    (["--seed", str(2**63)], "--seed"),
    (["--iterations", "0"], "--iterations"),
    (["--iterations", str(10**20)], "--iterations"),
    (["--time-limit", "nan"], "--time-limit"),
    (["--dims", "5"], "--dims"),
    (["--approach", "-1"], "--approach"),
]


@pytest.mark.parametrize("command", ["plan", "race"])
@pytest.mark.parametrize("flags, key", BAD_FLAGS)
def test_bad_flag_is_one_line(command, flags, key, tmp_path, capsys):
    assert main([command, TRACK, *flags, "--out", str(tmp_path / "x")]) == 2
    assert one_line(capsys).startswith(f"gateplan {command}: {key}: ")


@pytest.mark.parametrize(
    "flags, key",
    [
        (["--v-max", "0"], "--v-max"),
        (["--scaling", "fast"], "--scaling"),
        (["--ctrl-freq", "7"], "--ctrl-freq"),
    ],
)
def test_bad_flight_flag_is_one_line(flags, key, capsys):
    assert main(["fly", TRACK, *flags]) == 2
    assert one_line(capsys).startswith(f"gateplan fly: {key}: ")


@pytest.mark.integration
def test_a_bad_config_is_refused_quickly_by_the_installed_command(tmp_path):
    cfg = tmp_path / "bad.toml"
    cfg.write_text("[plan]\ndims = 5\n")
    r = run_cli(["fly", TRACK, "--config", str(cfg)])
    assert r.returncode == 2 and r.stderr.strip() == (
        f"gateplan fly: {cfg}: plan.dims: Input should be 2 or 3, got 5"
    )


def test_echoed_values_are_cut():
    with pytest.raises(ConfigError) as e:
        PlanSettings(planner="x", seed="9" * 10000)
    assert len(e.value.lines) == 1 and len(e.value.lines[0]) < 200


# ---- the sweep: refused at the config check, before any run --------------------------------


def sweep(bench: str = "", flight: str = "", planners: str = "") -> str:
    return (
        f'[bench]\ntracks = ["{TRACK}"]\nseeds = [1]\niterations = 20\n{bench}\n'
        f'[[planners]]\nname = "ompl-rrtconnect"\n{planners}\n[flight]\n{flight}\n'
    )


@pytest.mark.parametrize(
    "bench, flight, planners, key",
    [
        ("", 'v_max = "fast"', "", "flight.v_max"),
        ("", "", "range = 0", "planners[0].range"),
        ("", "", "range = -1", "planners[0].range"),
        ("run_timeout = 3e6", "", "", "bench.run_timeout"),
        ("dims = 4", "", "", "bench.dims"),
    ],
)
def test_sweep_mistakes_are_one_line(bench, flight, planners, key, tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(sweep(bench, flight, planners))
    with pytest.raises(ConfigError) as e:
        read_config(p)
    assert len(e.value.lines) == 1 and e.value.lines[0].startswith(f"{p}: {key}: ")


@pytest.mark.parametrize(
    "seeds, iterations",
    [
        ("[9223372036854775808]", "20"),
        ("[-1]", "20"),
        ("1000000000", "20"),
        ("0", "20"),
        ("[1]", "100000000000000000000"),
    ],
)
def test_sweep_seeds_and_budgets_are_bounded(seeds, iterations, tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(
        sweep()
        .replace("seeds = [1]", f"seeds = {seeds}")
        .replace("iterations = 20", f"iterations = {iterations}")
    )
    with pytest.raises(ConfigError) as e:
        read_config(p)
    assert len(e.value.lines) == 1
    assert re.match(rf"{re.escape(str(p))}: bench\.(seeds|iterations)", e.value.lines[0])


@pytest.mark.integration
def test_sweep_with_a_wrong_flight_value_exits_2_before_any_run(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(sweep(flight='v_max = "fast"'))
    out = tmp_path / "out"
    r = run_cli(["bench", str(p), "--out", str(out), "--no-progress"])
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == [
        f"gateplan bench: {p}: flight.v_max: Input should be a valid number, got 'fast'"
    ]
    assert not out.exists()


@pytest.mark.parametrize("value", ["3e6", "0", "nan"])
def test_run_timeout_flag_is_honoured_or_refused(value, tmp_path, capsys):
    p = tmp_path / "s.toml"
    p.write_text(sweep())
    assert main(["bench", str(p), "--run-timeout", value, "--out", str(tmp_path / "o")]) == 2
    assert one_line(capsys).startswith("gateplan bench: --run-timeout: ")
    assert not (tmp_path / "o").exists()


def test_biggest_seed_plans():
    import planners

    track = load_track(TRACK)
    plan = planners.plan_race(track, "ompl-rrtconnect", seed=2**63 - 1, iterations=200)
    assert plan.seed == 2**63 - 1 and len(plan.results) == len(plan.legs)


# ---- planner parameters are declared, and checked before any planning ----------------------


@pytest.mark.parametrize(
    "planner, params, key",
    [
        ("ompl-rrt", {"goal_bias": 1.5}, "goal_bias"),
        ("ompl-rrt", {"range": -1}, "range"),
        ("ompl-rrtstar", {"range": 0}, "range"),
        ("biased-rrtstar", {"goal_bias": -0.1}, "goal_bias"),
        ("ompl-fmt", {"num_samples": 2.5}, "num_samples"),
        ("ompl-prm", {"max_nearest_neighbors": 0}, "max_nearest_neighbors"),
        ("ompl-rrt", {"rnage": 1}, "rnage"),
    ],
)
def test_planner_parameters_are_checked_before_planning(planner, params, key):
    import collision
    import planners

    track = load_track(TRACK)
    world = collision.World.from_track(track)
    with pytest.raises(ConfigError) as e:
        planners.plan_race(track, planner, params, iterations=50, world=world)
    assert len(e.value.lines) == 1 and f"params.{key}: " in e.value.lines[0]
    assert world.segment_checks == 0


@pytest.mark.parametrize(
    "kw, key",
    [
        ({"seed": -5}, "seed"),
        ({"seed": 2**63}, "seed"),
        ({"iterations": 0}, "iterations"),
        ({"dims": 5}, "dims"),
        ({"time_limit": float("inf")}, "time_limit"),
    ],
)
def test_plan_race_arguments_are_checked(kw, key):
    import planners

    with pytest.raises(ConfigError) as e:
        planners.plan_race(load_track(TRACK), "ompl-rrtconnect", **kw)
    assert e.value.lines[0].startswith(f"plan_race: {key}: ")


def test_ompl_planners_default_to_2000_iterations_when_unbudgeted():
    import planners

    plan = planners.plan_race(load_track(TRACK), "ompl-rrt", seed=1)
    assert plan.budget == planners.Budget()
    assert plan.to_dict()["budget"] == {"iterations": None, "time_limit": None}
    assert all(r.iterations <= 2001 for r in plan.results)


# ---- one definition, one default --------------------------------------------------------


def test_one_default_for_the_limits():
    import inspect

    from planners.motion.trajectory import build_trajectory, fit_trajectory

    d = TrajectorySettings()
    assert (d.v_max, d.a_max) == (4.0, 8.0)
    assert (FlightSettings().v_max, FlightSettings().a_max) == (4.0, 8.0)
    for fn in (build_trajectory, fit_trajectory):  # they take the settings whole
        assert inspect.signature(fn).parameters["settings"].default == d


def test_settings_have_a_json_schema_and_are_reusable():
    for model in (PlanSettings, TrajectorySettings, FlightSettings, RunConfig, SweepConfig):
        schema = model.model_json_schema()
        assert schema["type"] == "object" and schema["properties"]
    assert PlanSettings.model_json_schema()["properties"]["seed"]["exclusiveMaximum"] == 2**63
    with pytest.raises(InputError):
        FlightSettings(v_max=0)


# ---- plugins: explicit, after validation, never from the current folder ---------------------

PLUGIN = "import pathlib\npathlib.Path({marker!r}).write_text('imported')\n"


@pytest.fixture
def plugin_dir(tmp_path, monkeypatch):
    d = tmp_path / "downloaded"
    d.mkdir()
    marker = tmp_path / "marker"
    (d / "helpers.py").write_text(PLUGIN.format(marker=str(marker)))
    monkeypatch.setattr(sys, "path", [p for p in sys.path if p not in ("", str(d))])
    sys.modules.pop("helpers", None)
    return d, marker


@pytest.mark.parametrize("entry", ["helpers", "helpers.py"])
def test_plugins_of_an_invalid_config_are_not_imported(plugin_dir, entry, monkeypatch):
    d, marker = plugin_dir
    monkeypatch.chdir(d)
    cfg = d / "sweep.toml"
    cfg.write_text(sweep(f'plugins = ["{entry}"]', flight="v_max = -1"))
    with pytest.raises(ConfigError):
        read_config(cfg)
    assert not marker.exists()


def test_a_plugin_is_not_found_in_the_current_folder(plugin_dir, monkeypatch):
    d, marker = plugin_dir
    monkeypatch.chdir(d)
    cfg = d / "sweep.toml"
    cfg.write_text(sweep('plugins = ["helpers"]'))
    with pytest.raises(ConfigError) as e:
        read_config(cfg)
    assert "cannot import plugin 'helpers'" in e.value.lines[0]
    assert not marker.exists() and "helpers" not in sys.modules


def test_a_plugin_file_is_found_relative_to_the_config(plugin_dir, tmp_path, monkeypatch):
    d, marker = plugin_dir
    monkeypatch.chdir(tmp_path)
    cfg = d / "sweep.toml"
    cfg.write_text(sweep('plugins = ["helpers.py"]'))
    config = read_config(cfg)
    assert marker.exists() and config.plugins == (str((d / "helpers.py").resolve()),)


@pytest.mark.integration
def test_the_command_line_does_not_import_from_the_current_folder(plugin_dir):
    d, marker = plugin_dir
    cfg = d / "sweep.toml"
    cfg.write_text(sweep('plugins = ["helpers"]'))
    r = run_cli(["bench", str(cfg), "--out", str(d / "out"), "--no-progress"], cwd=d)
    assert r.returncode == 2 and "cannot import plugin 'helpers'" in r.stderr
    assert not marker.exists()


def test_readme_says_plugins_run_code():
    assert (
        "A config with plugins runs\ncode" in BENCH_PAGE
        or "config with plugins runs code" in BENCH_PAGE.replace("\n", " ")
    )


# ---- the public API, as the README shows it --------------------------------------------------


def test_readme_script_runs_as_written(tmp_path, monkeypatch, capsys):
    block = re.search(r"## Python API.*?```python\n(.*?)```", README, re.S)
    assert block, "the README's Python API script"
    monkeypatch.chdir(tmp_path)
    exec(compile(block.group(1), "README.md", "exec"), {"__name__": "__readme__"})
    length, success, lap = capsys.readouterr().out.split()
    assert float(length) > 0 and success == "True" and float(lap) > 0


def test_results_are_frozen_with_to_dict():
    import dataclasses

    import experiments

    track = experiments.load_track("aer1217")
    result = experiments.race(track, planner="ompl-rrtconnect", seed=1, iterations=300)
    for value in (result, result.plan, result.trajectory, result.flight):
        assert dataclasses.is_dataclass(value) and value.__dataclass_params__.frozen
        assert isinstance(value.to_dict(), dict)
    assert result.success and [s.name for s in result.stages] == ["plan", "trajectory", "flight"]


def test_load_track_validates_and_takes_names(tmp_path):
    import experiments

    assert (
        experiments.load_track("forest").name
        == load_track(TRACK.replace("aer1217.toml", "forest.toml")).name
    )
    bad = tmp_path / "bad.toml"
    bad.write_text(
        Path(TRACK).read_text().replace("pos = [-0.5, 2.0, 1.0]", "pos = [-0.5, 2.0, 0.05]")
    )
    with pytest.raises(experiments.TrackError):
        experiments.load_track(str(ROOT / "tests/experiments/bad_tracks/start-inside-pole.toml"))


def test_version(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0
    assert re.fullmatch(r"gateplan \S+\n", capsys.readouterr().out)


def test_a_hover_starts_in_the_air():
    from experiments.flight.settings import FlightSettings
    from planners.errors import ConfigError

    assert FlightSettings().from_ground
    assert not FlightSettings(hover_s=1.0).from_ground
    with pytest.raises(ConfigError, match="from_ground"):
        FlightSettings(hover_s=1.0, from_ground=True)
