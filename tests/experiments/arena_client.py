"""A minimal Shiny client: asks a running Planner Arena for its progress plot, as a browser does.

Shiny's browser side speaks JSON over a websocket (`/websocket/`): an `init` message with every
input (and the `.clientdata_*` sizes a plot output needs), then `update` messages; the server
answers with `values` (rendered outputs: a plot is a dict with a base64 PNG `src`) and
`errors` (an output whose code raised). Nothing of the Arena is copied: its own server code
loads the database, joins the tables and draws the loess-smoothed plot.
"""

from __future__ import annotations

import json
import time

PLOT = "progress-plot"


def _inputs(
    experiment: str, attribute: str, version: str, planners: list[str], params: dict
) -> dict:
    """What the page sends: the sidebar's inputs as their widgets start (each experiment
    parameter's select at its first value, as the Arena's `problem_parameter_widget` makes it)."""
    widgets = {
        "progress-problem_param" + name.replace(" ", "_"): str(value)
        for name, value in params.items()
    }
    return {
        **widgets,
        "database": None,  # the file-upload input: nothing uploaded, the default database
        "navbar": "progress",
        ".clientdata_pixelratio": 1,
        ".clientdata_url_protocol": "http:",
        ".clientdata_url_hostname": "127.0.0.1",
        ".clientdata_url_pathname": "/",
        ".clientdata_url_search": "",
        ".clientdata_url_hash_initial": "",
        ".clientdata_url_hash": "",
        ".clientdata_singletons": "",
        f".clientdata_output_{PLOT}_width": 640,
        f".clientdata_output_{PLOT}_height": 400,
        f".clientdata_output_{PLOT}_hidden": False,
        ".clientdata_output_progress-plot_num_measurements_hidden": True,
        "progress-problem": experiment,
        "progress-attribute": attribute,
        "progress-version": version,
        "progress-planners": planners,
        "progress-advanced_options": False,
        "progress-show_measurements": False,
        "progress-opacity": 50,
    }


def experiment_parameters(db_path) -> dict[str, dict]:
    """experiment name -> {parameter: value}: the columns Planner Arena shows as "Problem
    parameters" (those after the 12 it knows, named with spaces as its reader renames them)."""
    import sqlite3

    con = sqlite3.connect(db_path)
    try:
        cur = con.execute("SELECT * FROM experiments")
        cols = [d[0] for d in cur.description]
        out = {}
        for row in cur.fetchall():
            rec = dict(zip(cols, row, strict=True))
            out[rec["name"]] = {
                c.replace("_", " "): rec[c] for c in cols[12:] if rec[c] is not None
            }
        return out
    finally:
        con.close()


def progress_plots(
    url: str,
    requests: list[tuple[str, str, str, list[str]]],
    timeout: float = 60.0,
    params: dict[str, dict] | None = None,
) -> list[tuple[str, str, object]]:
    """For each (experiment, attribute, version, planners): ("ok", png bytes length) or
    ("error", message) or ("none", None) when the server drew nothing (no data). `params`
    (from `experiment_parameters`) are sent as the page's parameter selects would be."""
    from websockets.sync.client import connect

    out = []
    ws_url = url.replace("http://", "ws://").rstrip("/") + "/websocket/"
    with connect(ws_url, open_timeout=timeout, max_size=2**26) as ws:
        first = True
        for exp, attr, version, planners in requests:
            data = _inputs(exp, attr, version, planners, (params or {}).get(exp, {}))
            if first:
                ws.send(json.dumps({"method": "init", "data": data}))
                first = False
            else:
                ws.send(json.dumps({"method": "update", "data": data}))
            out.append((exp, attr, _await_plot(ws, timeout)))
    return out


def _await_plot(ws, timeout: float):
    """Read one flush: busy .. idle, then the values and errors it sent (the plot, or nothing
    when the server drew nothing: no data). A closed connection is the server gone."""
    deadline = time.monotonic() + timeout
    idle = False
    while time.monotonic() < deadline:
        try:
            raw = ws.recv(timeout=max(0.1, deadline - time.monotonic()))
        except TimeoutError:
            break
        msg = json.loads(raw)
        if msg.get("busy") == "idle":
            idle = True
        errors = msg.get("errors") or {}
        if PLOT in errors:
            return ("error", errors[PLOT].get("message", str(errors[PLOT])))
        values = msg.get("values")
        if values is not None and PLOT in values:
            v = values[PLOT]
            if isinstance(v, dict) and str(v.get("src", "")).startswith("data:image/png;base64,"):
                return ("ok", len(v["src"]))
            return ("none", v)
        if idle and values is not None and not values:  # the flush ended without the plot
            return ("none", None)
    return ("timeout", None)
