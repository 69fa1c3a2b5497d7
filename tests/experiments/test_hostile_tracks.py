"""Hostile track files: `gateplan validate` answers each with exit 2 and one short line naming
the file (and the key), within 10 s, without a traceback; and a seeded fuzz of the shipped
tracks through the same `load_track` finds nothing but valid tracks and TrackErrors."""

from __future__ import annotations

import os
import random
import shutil
import signal
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import pytest

from experiments.cli import main
from experiments.tracks import TrackError, load_track, shipped_names
from tests.experiments.test_tracks import MINIMAL

BASE = MINIMAL  # a valid two-gate track; its gate id 1 is gates[1]

LAUGHS = (  # 272 bytes that a naive YAML loader expands to 9**7 strings
    'a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n'
    "b: &b [*a,*a,*a,*a,*a,*a,*a,*a,*a]\nc: &c [*b,*b,*b,*b,*b,*b,*b,*b,*b]\n"
    "d: &d [*c,*c,*c,*c,*c,*c,*c,*c,*c]\ne: &e [*d,*d,*d,*d,*d,*d,*d,*d,*d]\n"
    "f: &f [*e,*e,*e,*e,*e,*e,*e,*e,*e]\ng: &g [*f,*f,*f,*f,*f,*f,*f,*f,*f]\n"
)

# (file name, text, words the one stderr line must hold); each is a class from issue 8
HOSTILE = [
    ("laughs.yaml", LAUGHS, "YAML anchors (&'a') are not accepted"),
    ("nested.toml", BASE + "deep = " + "[" * 500 + "]" * 500 + "\n", "nested more than 64"),
    ("nested.yaml", "quadrotor_config: " + "[" * 500 + "]" * 500 + "\n", "nested more than 64"),
    ("nested-tables.toml", BASE + "[" + ".".join(["t"] * 500) + "]\n", "nested more than 64"),
    (
        "long-string.toml",
        BASE.replace('"minimal"', '"' + "x" * 5_000_000 + '"'),
        "name: a string of 5000000 characters",
    ),
    (
        "long-string.yaml",
        "quadrotor_config: " + "x" * 5_000_000 + "\n",
        "a value of 5000000 characters",
    ),
    (
        "long-name.toml",
        BASE.replace('"minimal"', '"' + "n" * 200 + '"'),
        "name: at most 100 characters, got 200",
    ),
    (
        "huge-int.toml",
        BASE.replace("id = 1", f"id = {2**70}"),
        f"gates[1].id: integer {2**70} does not fit in 64 bits",
    ),
    (
        "nan.toml",
        BASE.replace("yaw = 0.0", "yaw = nan"),
        "gates[1].yaw: expected a finite number, got nan",
    ),
    (
        "inf.toml",
        BASE.replace("pos = [0.0, 0.0]", "pos = [inf, 0.0]"),
        "gates[1].pos[0]: expected a finite number, got inf",
    ),
    (
        "inf.yaml",
        "quadrotor_config:\n  gates: [[.inf, 0, 0, 0, 0, 0, 0]]\n",
        "quadrotor_config.gates[0][0]: expected a finite number, got inf",
    ),
    (
        "underground-arena.toml",
        BASE.replace("[-2.0, -2.0, 0.0]", "[-2.0, -2.0, -3.0]"),
        "arena.low: z = -3 is below the ground",
    ),
    (
        "underground-gate.toml",
        BASE.replace("pos = [0.0, 0.0]", "pos = [0.0, 0.0, 0.1]"),
        "gates[1] (id 1): the opening reaches below the ground: its lower edge is at z = -0.1",
    ),
    (
        "gate-at-ground.toml",
        BASE.replace("pos = [0.0, 0.0]", "pos = [0.0, 0.0, 0.2]"),
        "gates[1] (id 1): the opening reaches below the ground: its lower edge is at z = 0",
    ),
    ("pole-at-ground.toml", BASE + "height = 0.0\n", "obstacles[0].height: must be > 0"),
    ("pole-below-ground.toml", BASE + "height = -1.0\n", "obstacles[0].height: must be > 0"),
]


def _gateplan() -> list[str]:
    exe = shutil.which("gateplan")
    return [exe] if exe else [sys.executable, "-m", "experiments.cli"]


def _check(path: str, code: int, err: str, words: str) -> None:
    assert code == 2, err
    assert "Traceback" not in err
    lines = err.splitlines()
    assert len(lines) == 1 and len(lines[0]) < 300, err[:2000]
    assert f"{path}: " in lines[0] and words in lines[0], lines[0]


@pytest.mark.parametrize("name, text, words", HOSTILE, ids=[h[0] for h in HOSTILE])
def test_hostile_file_is_one_line_exit_2(tmp_path, capsys, name, text, words):
    path = tmp_path / name
    path.write_text(text)
    t0 = time.monotonic()
    code = main(["validate", str(path)])
    assert time.monotonic() - t0 < 10
    out, err = capsys.readouterr()
    _check(str(path), code, err, words)
    assert "ok" not in out


@pytest.mark.integration
@pytest.mark.parametrize("kind", ["fifo", "dev-zero", "laughs"])
def test_hostile_file_through_the_command_line(tmp_path, kind):
    """The classes that hung or ate memory before, through the installed command, with a 10 s
    timeout: a FIFO nobody writes to, /dev/zero, and the nested aliases."""
    if kind == "fifo":
        path, words = str(tmp_path / "track.toml"), "is a FIFO (named pipe), not a track file"
        os.mkfifo(path)
    elif kind == "dev-zero":
        path, words = "/dev/zero", "is a character device, not a track file"
    else:
        path, words = str(tmp_path / "laughs.yaml"), "YAML anchors"
        Path(path).write_text(LAUGHS)
    r = subprocess.run(
        [*_gateplan(), "validate", path],
        capture_output=True,
        text=True,
        timeout=10,
        env=dict(os.environ, PYTHONWARNINGS="ignore"),
    )
    _check(path, r.returncode, r.stderr, words)


def test_size_limit_refuses_big_files_unread(tmp_path):
    path = tmp_path / "big.toml"
    with open(path, "wb") as f:
        f.truncate(11 * 1024 * 1024)  # sparse: 11 MB that would take long to parse as TOML
    with pytest.raises(TrackError) as e:
        load_track(path)
    assert e.value.problems == [f"{path}: track file is 11.0 MB, over the limit of 10.0 MB"]


def test_a_flood_of_problems_is_capped(tmp_path, capsys):
    text = BASE + "".join(f"[[gates]]\nid = {i}\npos = 'x'\nyaw = 'y'\n" for i in range(2, 200))
    path = tmp_path / "flood.toml"
    path.write_text(text)
    assert main(["validate", str(path)]) == 2
    lines = capsys.readouterr().err.splitlines()
    assert 2 <= len(lines) <= 21 and "more problem(s)" in lines[-1]


# ---- loading by name --------------------------------------------------------------------------


def test_shipped_tracks_load_by_name(capsys, tmp_path, monkeypatch):
    names = shipped_names()
    assert {"aer1217", "forest", "low-loop", "lsy-level0"} <= set(names)
    assert names["aer1217"].endswith("aer1217.toml")  # the native file beats its YAML twin
    assert load_track("forest") == load_track(names["forest"])
    assert main(["validate", "-q", "forest", "low-loop"]) == 0
    assert capsys.readouterr().out.splitlines() == [
        "forest: ok (forest, 6 gates)",
        "low-loop: ok (low-loop, 4 gates)",
    ]
    assert main(["validate", "forst"]) == 2
    err = capsys.readouterr().err
    assert err.splitlines() == [
        "gateplan validate: forst: no such file, and no shipped track of that name "
        f"(shipped: {', '.join(names)})"
    ]
    out = tmp_path / "plan.json"
    assert (
        main(
            [
                "plan",
                "aer1217",
                "--planner",
                "ompl-rrtconnect",
                "--iterations",
                "300",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    assert '"aer1217-course"' in out.read_text()
    monkeypatch.chdir(tmp_path)  # a file of that name in the current folder is a path, not a name
    Path("forest").write_text(BASE)
    with pytest.raises(TrackError, match="unknown track format"):
        load_track("forest")


# ---- fuzz ---------------------------------------------------------------------------------------

TOKENS = [
    "[",
    "]",
    "{",
    "}",
    "=",
    ",",
    '"',
    "'",
    "\n",
    "nan",
    "inf",
    "-inf",
    "1e999",
    "-1",
    "0",
    str(2**70),
    "9" * 40,
    "true",
    "[[gates]]\n",
    "[arena]\n",
    "&a ",
    "*a",
    "- ",
    ": ",
    "!!python/object:os.system ",
    "0x",
    "..",
    "#",
    "\\",
    "\x00",
    "\u00e9",
    "id = 1\n",
    "yaw = ",
    "pos = [",
    "high",
    "low",
    'type = "low"\n',
    "env",
    ".",
    "-",
    "  ",
]


def _mutate(data: str, rng: random.Random) -> str:
    for _ in range(rng.randint(1, 4)):
        i = rng.randrange(len(data) + 1)
        op = rng.random()
        if op < 0.35:
            data = data[:i] + rng.choice(TOKENS) + data[i:]
        elif op < 0.55:
            data = data[:i] + data[i + rng.randint(1, 20) :]
        elif op < 0.75 and data:
            j = rng.randrange(len(data))
            data = data[:i] + data[j : j + rng.randint(1, 60)] + data[i:]
        elif op < 0.9:  # replace a number by another
            data = (
                data[:i]
                + rng.choice(["-3", "0.0", "1e-300", "100.5", "nan", "2.0"])
                + data[i + rng.randint(1, 4) :]
            )
        else:
            data = data[:i] + chr(rng.randrange(1, 256)) + data[i + 1 :]
    return data


@contextmanager
def _deadline(seconds: float):
    """A hang becomes a test failure instead of a stuck suite."""

    def alarm(signum, frame):
        raise TimeoutError(f"took longer than {seconds} s")

    old = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


@pytest.mark.integration
def test_fuzzed_shipped_tracks_are_valid_or_one_track_error(tmp_path):
    rng = random.Random(8)
    sources = [Path(p) for p in shipped_names().values()]
    sources += [p for p in Path(sources[0]).parent.glob("*.y*ml") if p not in sources]
    outcomes = {"valid": 0, "error": 0}
    cli_files = []
    for n in range(300):
        src = sources[n % len(sources)]
        path = tmp_path / f"fuzz-{n}{src.suffix}"
        path.write_text(_mutate(src.read_text(), rng), encoding="utf-8", errors="replace")
        t0 = time.monotonic()
        with _deadline(10):
            try:
                load_track(path)
                outcomes["valid"] += 1
            except TrackError as e:
                outcomes["error"] += 1
                assert e.problems and len(e.problems) <= 21
                assert all(p.startswith(f"{path}: ") and len(p) < 400 for p in e.problems)
        assert time.monotonic() - t0 < 5, path
        if n % 60 == 0:
            cli_files.append(str(path))
    assert outcomes["valid"] > 10 and outcomes["error"] > 100, outcomes
    r = subprocess.run(
        [*_gateplan(), "validate", "-q", *cli_files],
        capture_output=True,
        text=True,
        timeout=60,
        env=dict(os.environ, PYTHONWARNINGS="ignore"),
    )
    assert r.returncode in (0, 2) and "Traceback" not in r.stderr, r.stderr
    assert len(r.stderr) < 20_000
