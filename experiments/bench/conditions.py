"""The conditions a sweep's timings were taken under: machine, load, workers, versions, budgets.

Times mean little without them: on a machine whose load average exceeds its cores every run
waits for a core, and the planners that take a millisecond suffer most. A sweep writes
`conditions.json` into its folder when it starts (load at start) and again when it ends (load
at end); the report and the service's comparison show the same. One that starts with the load
above the core count says once that its timings will be noisy (`noisy`, `note`).
"""

from __future__ import annotations

import os
import platform
from pathlib import Path
from typing import Any

from experiments.outputs import write_json

CONDITIONS_FILE = "conditions.json"


def cpu_model() -> str:
    """The CPU's model name (Linux /proc/cpuinfo), else what the platform says."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def load_average() -> float:
    """The 1-minute load average (NaN where the platform has none)."""
    try:
        return float(os.getloadavg()[0])
    except OSError:
        return float("nan")


def _dist_version(name: str) -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(name)
    except PackageNotFoundError:
        return "not installed"


def versions() -> dict[str, str]:
    return {
        "gateplan": _dist_version("gateplan"),
        "ompl": _dist_version("ompl"),
        "numba": _dist_version("numba"),
        "python": platform.python_version(),
    }


def noisy_note(load: float, cores: int) -> str:
    """The one line a sweep says when it starts on a loaded machine ("" when it is not)."""
    if load > cores:
        return (
            f"load average {load:.2f} is above the {cores} cores at the start: "
            "timings will be noisy (runs wait for a core); compare ratios, not seconds"
        )
    return ""


def start_conditions(workers: int, budgets: dict[str, Any]) -> dict:
    """Conditions at a sweep's start (`load_end` = `load_start` until `finish_conditions`)."""
    cores = os.cpu_count() or 1
    load = load_average()
    note = noisy_note(load, cores)
    return {
        "cpu": cpu_model(),
        "cores": int(cores),
        "load_start": load,
        "load_end": load,
        "workers": int(workers),
        "versions": versions(),
        "budgets": dict(budgets),
        "noisy": bool(note),
        "note": note,
    }


def finish_conditions(cond: dict) -> dict:
    """The same conditions with the load average at the end."""
    return {**cond, "load_end": load_average()}


def write_conditions(out: str | Path, cond: dict) -> Path:
    path = Path(out) / CONDITIONS_FILE
    write_json(path, cond)
    return path


def read_conditions(out: str | Path) -> dict | None:
    """The folder's conditions, or None when it has none (a sweep from before they existed)."""
    import json

    try:
        return json.loads((Path(out) / CONDITIONS_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def conditions_text(cond: dict | None) -> str:
    """One paragraph for a report."""
    if not cond:
        return "Conditions: not recorded (a sweep from before gateplan recorded them)."
    v = cond.get("versions", {})
    b = cond.get("budgets", {})
    budget = ", ".join(f"{k} {val}" for k, val in b.items() if val is not None) or "none"
    text = (
        f"Conditions: {cond.get('cpu')}, {cond.get('cores')} cores, load average "
        f"{cond.get('load_start', float('nan')):.2f} at start and "
        f"{cond.get('load_end', float('nan')):.2f} at end, {cond.get('workers')} workers; "
        f"gateplan {v.get('gateplan')}, ompl {v.get('ompl')}, numba {v.get('numba')}, "
        f"python {v.get('python')}; budgets: {budget}. Planning times exclude each run's "
        "one-time warm-up (column warmup_s)."
    )
    if cond.get("noisy"):
        text += f" NOTE: {cond.get('note')}."
    return text
