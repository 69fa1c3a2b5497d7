"""How long a fresh `gateplan` takes to start: `python -m experiments.perf.startup`.

Runs each command in fresh processes from an empty folder (`--runs` rounds, the commands in
turn; the median wall and CPU seconds) and prints them beside `python -c pass` measured in the
same run, as ratios: the seconds depend on the machine's load, the ratios (and CPU) less so.
Targets (idle machine): `gateplan plan forest` <= 0.7 s, `gateplan --version` <= 0.3 s; the
`numba floor` row (one cached `njit` call) is what any command running compiled code pays. Then
the `-X importtime` top offenders of `plan forest` (cumulative seconds per top-level import and
the level below), which say where the time goes.
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = str(Path(__file__).resolve().parents[2])
COMMANDS = {
    "python -c pass": ["-c", "pass"],
    "gateplan --version": ["-m", "experiments.cli", "--version"],
    "gateplan plan forest": ["-m", "experiments.cli", "plan", "forest"],
    "numba floor": ["floor.py"],
}
# The least a command that runs compiled code pays: import numba and call one cached function
# (numba then loads its whole lowering registry, whose BLAS check imports scipy.linalg).
FLOOR = """import numba

@numba.njit(cache=True)
def one(x):
    return x + 1

one(1)
"""
TARGETS = {"gateplan --version": 0.3, "gateplan plan forest": 0.7}


def environment() -> dict[str, str]:
    """This checkout first on the path, whatever the installed copy points at."""
    env = dict(os.environ)
    env["PYTHONPATH"] = ROOT + os.pathsep * bool(env.get("PYTHONPATH")) + env.get("PYTHONPATH", "")
    return env


def once(args: list[str], folder: str) -> tuple[float, float]:
    """(wall, CPU) seconds of one fresh process (CPU: user + system, the child's own)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(
        [sys.executable, *args], cwd=folder, env=environment(), check=True, capture_output=True
    )
    seconds = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return seconds, after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime


def medians(folder: str, runs: int) -> dict[str, tuple[float, float]]:
    """Median (wall, CPU) per command; the commands take turns, so load hits them alike."""
    got: dict[str, list[tuple[float, float]]] = {name: [] for name in COMMANDS}
    for _ in range(runs):
        for name, args in COMMANDS.items():
            got[name].append(once(args, folder))
    return {
        name: (statistics.median(w for w, _ in t), statistics.median(c for _, c in t))
        for name, t in got.items()
    }


def import_offenders(args: list[str], folder: str, top: int) -> list[tuple[int, str]]:
    """The slowest imports (cumulative us), top-level and one level below, from -X importtime."""
    done = subprocess.run(
        [sys.executable, "-X", "importtime", *args],
        cwd=folder,
        env=environment(),
        check=True,
        capture_output=True,
        text=True,
    )
    rows = []
    for line in done.stderr.splitlines():
        match = re.match(r"import time:\s+\d+ \|\s+(\d+) \|( *)(\S+)", line)
        if match and len(match.group(2)) <= 3:
            rows.append((int(match.group(1)), match.group(2) + match.group(3)))
    return sorted(rows, reverse=True)[:top]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(allow_abbrev=False, description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=7, help="fresh processes per command")
    parser.add_argument("--top", type=int, default=15, help="import offenders to print")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as folder:
        Path(folder, "floor.py").write_text(FLOOR)
        once(COMMANDS["numba floor"], folder)  # its cache, like plan's, is warm when timed
        once(COMMANDS["gateplan plan forest"], folder)  # warm the numba cache and disk
        figures = medians(folder, args.runs)
        base, base_cpu = figures["python -c pass"]
        print(f"startup, median of {args.runs} fresh processes, load {os.getloadavg()[0]:.2f}")
        for name, (seconds, cpu) in figures.items():
            target = f"  (target <= {TARGETS[name]:.1f} s idle)" if name in TARGETS else ""
            print(
                f"  {name:22s} {seconds:6.3f} s wall {seconds / base:6.2f}x, "
                f"{cpu:6.3f} s CPU {cpu / base_cpu:6.2f}x python -c pass{target}"
            )
        print("import time of `plan forest` (cumulative, top-level and the level below):")
        for micros, name in import_offenders(COMMANDS["gateplan plan forest"], folder, args.top):
            print(f"  {micros / 1e6:6.3f} s  {name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
