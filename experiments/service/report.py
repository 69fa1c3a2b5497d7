"""A race job's `report.html`: one self-contained page (its figures inlined), so a downloaded
report opens anywhere without the job's other files."""

from __future__ import annotations

import base64
import html
from pathlib import Path

from experiments.outputs import write_text

FIGURES = ("top.png", "3d.png", "speed_error.png")


def _fmt(value, digits: int = 3) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.{digits}f}"
    return html.escape(str(value))


def _method(traj: dict) -> str | None:
    if not traj:
        return None
    made = f"{traj.get('method')} ({traj.get('scaling')} scaling)"
    if traj.get("fallback"):
        return f"{made}; {traj.get('requested')} fell back: {traj.get('fallback_reason')}"
    return made


def race_report(out: Path, record: dict) -> Path:
    run = record["run"]
    plan = record.get("plan") or {}
    traj = record.get("trajectory") or {}
    flight = record.get("flight") or {}
    rows = [
        ("track", run["track"]),
        ("planner", run["planner"]),
        ("seed", run["seed"]),
        ("solved", "yes" if run["solved"] else "no"),
        ("legs", len(plan.get("legs", []))),
        ("path length (m)", run.get("length")),
        ("planning time (s)", run.get("planning_time_s")),
        ("trajectory", _method(traj)),
        ("planned lap (s)", traj.get("lap_duration_s")),
        ("flight", "success" if run["flight_success"] else (run["failure"] or "not flown")),
        ("lap time (s)", flight.get("lap_time_s")),
        ("race time (s, from the ground)", flight.get("race_time_s")),
        ("max tracking error (m)", flight.get("max_tracking_error_m")),
        ("min clearance flown (m)", flight.get("flown_clearance_m")),
    ]
    table = "\n".join(f"<tr><th>{html.escape(k)}</th><td>{_fmt(v)}</td></tr>" for k, v in rows)
    figures = []
    for name in FIGURES:
        p = out / name
        if p.is_file():
            data = base64.b64encode(p.read_bytes()).decode()
            figures.append(
                f'<figure><img alt="{name}" src="data:image/png;base64,{data}">'
                f"<figcaption>{name}</figcaption></figure>"
            )
    title = f"gateplan race: {html.escape(str(run['track']))}, {html.escape(run['planner'])}"
    page = f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>{title}</title>
<style>body{{font:14px sans-serif;margin:2em;max-width:1100px}}th{{text-align:left;
padding-right:1.5em}}img{{max-width:100%}}figure{{margin:1em 0}}</style></head>
<body><h1>{title}</h1>
<table>{table}</table>
{"".join(figures)}
</body></html>
"""
    return write_text(out / "report.html", page)
