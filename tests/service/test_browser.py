"""The page in a real browser: headless Debian Chromium driven by Playwright.

It opens `/` of `gateplan serve` started as the README says, plans, flies, uploads a bad track,
compares (results, charts), cancels and pages the jobs, reading the page and its canvases. No
request may leave the server (the page works offline). Without /usr/bin/chromium the test is
skipped, except in CI (CI=true), where a missing browser is a failure: `.ci/run` installs it.
"""

from __future__ import annotations

import os
import shutil
from types import SimpleNamespace

import httpx
import pytest

from tests.service.conftest import TOKEN

CHROMIUM = "/usr/bin/chromium"
ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
SCREENSHOT = os.environ.get("GATEPLAN_SCREENSHOT")  # where to keep the page's picture


def need_browser() -> None:
    if os.path.exists(CHROMIUM):
        return
    if os.environ.get("CI") == "true":
        pytest.fail(f"CI: no browser at {CHROMIUM} (.ci/run installs Debian's chromium)")
    pytest.skip(f"no browser at {CHROMIUM} (apt-get install chromium to run this test)")


def path_pixels(page, canvas: str, rgb: tuple[int, int, int]) -> int:
    """How many pixels of `canvas` have the path's colour."""
    return page.evaluate(
        """([id, rgb]) => {
        const c = document.getElementById(id), d = c.getContext('2d')
            .getImageData(0, 0, c.width, c.height).data;
        let n = 0;
        for (let i = 0; i < d.length; i += 4) {
            if (Math.abs(d[i] - rgb[0]) < 8 && Math.abs(d[i + 1] - rgb[1]) < 8 &&
                Math.abs(d[i + 2] - rgb[2]) < 8 && d[i + 3] > 200) n++;
        }
        return n;
    }""",
        [canvas, list(rgb)],
    )


BAD_TRACK = (
    'name = "bad"\n[arena]\nlow = [0, 0]\n[[gates]]\nid = 1\ncenter = [0, 0]\nyaw = "x"\n'
    "[[gates]]\nid = 1\ncenter = [1, 1, 1]\n"
)


def rgb(color: str) -> tuple[int, int, int]:
    return tuple(int(color[i : i + 2], 16) for i in (1, 3, 5))


def open_page(ctx, url: str, outside: list[str], errors: list[str]):
    page = ctx.new_page()
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(url)
    page.fill("#token", TOKEN)  # ignored by a server without a token; sent all the same
    page.dispatch_event("#token", "change")
    page.wait_for_selector("#track-select option[value='aer1217']", state="attached")
    page.wait_for_function("document.getElementById('track-info').textContent.includes('gates')")
    return page


def test_the_page_plans_flies_compares_cancels_and_pages(readme_server, tmp_path):
    """On `gateplan serve` started as the README says (a fresh folder, no options): every
    planner listed in its palette colour; Plan draws the path; Fly flies it (lap, success, the
    flown path drawn); a bad upload lists every problem; Start comparison runs to its results,
    whose charts are drawn in the page; Cancel stops a running comparison; the jobs list pages."""
    need_browser()
    from playwright.sync_api import sync_playwright

    from experiments.palette import planner_color

    _, _, url, _ = readme_server
    server = SimpleNamespace(url=url)
    planners = httpx.get(url + "/api/planners").json()
    ours = rgb(planner_color("biased-rrtstar"))
    rrtc = rgb(planner_color("ompl-rrtconnect"))
    outside: list[str] = []
    errors: list[str] = []
    with sync_playwright() as p:
        ctx = p.chromium.launch_persistent_context(
            str(tmp_path / "profile"),
            executable_path=CHROMIUM,
            headless=True,
            args=ARGS,
            viewport={"width": 1400, "height": 1250},
        )
        try:
            ctx.on(
                "request",
                lambda r: (
                    None
                    if r.url.startswith((server.url, "blob:", "data:"))
                    else outside.append(r.url)
                ),
            )
            page = open_page(ctx, server.url + "/", outside, errors)
            # every registered planner, available or not, each swatch in its palette colour
            labels = page.locator("#planner-list label")
            assert labels.count() == len(planners)
            swatches = page.eval_on_selector_all(
                "#planner-list label .swatch", "els => els.map(e => e.style.background)"
            )
            want = [f"rgb({', '.join(map(str, rgb(x['color'])))})" for x in planners]
            assert swatches == want
            shipped = [
                c for c, x in zip(swatches, planners, strict=True) if "test-" not in x["name"]
            ]
            assert len(set(shipped)) == len(shipped)
            unavailable = [x["name"] for x in planners if not x["available"]]
            for name in unavailable:
                assert page.is_disabled(f"#planner-list input[value='{name}']")

            # plan, then fly the planned path
            assert path_pixels(page, "top", ours) == 0  # nothing drawn yet
            page.fill("#iterations", "300")
            page.click("#plan-btn")
            page.wait_for_selector("#top[data-paths='1']", timeout=60_000)
            assert "planned in" in page.text_content("#plan-status")
            planned = path_pixels(page, "top", ours)
            assert planned > 200 and path_pixels(page, "view3d", ours) > 200
            page.click("#plan-table button.fly")
            page.wait_for_selector("#top[data-paths='2']", timeout=120_000)
            assert "flown: lap" in page.text_content("#fly-status")
            assert page.text_content("#fly-table .fly-success") == "yes"
            assert float(page.text_content("#fly-table .fly-lap")) > 0
            assert path_pixels(page, "top", ours) > planned  # the flown path, dashed, on top

            # a bad upload: every problem listed
            bad = tmp_path / "bad.toml"
            bad.write_text(BAD_TRACK)
            page.set_input_files("#track-file", str(bad))
            page.wait_for_function("document.getElementById('track-problems').children.length > 0")
            problems = page.locator("#track-problems li").all_text_contents()
            assert len(problems) == 10, problems
            assert any("gates[1].id: duplicate gate id 1" in x for x in problems)
            assert "10 problem(s)" in page.text_content("#track-info")
            page.select_option("#track-select", "aer1217")
            page.wait_for_function(
                "document.getElementById('track-problems').children.length === 0"
            )

            # a comparison to its results, charts drawn in the page
            page.check("#planner-list input[value='ompl-rrtconnect']")
            page.fill("#seeds", "1")
            page.fill("#iterations", "200")
            page.click("#bench-btn")
            page.wait_for_selector("#results-table tr:nth-child(3)", timeout=120_000)
            table = page.text_content("#results-table")
            assert "biased-rrtstar" in table and "ompl-rrtconnect" in table
            assert "aer1217" in table  # per track x planner
            for chart in ("chart-time", "chart-length", "chart-solved"):
                assert page.get_attribute(f"#{chart}", "data-bars") == "2", chart
                assert path_pixels(page, chart, ours) > 300, chart
                assert path_pixels(page, chart, rrtc) > 300, chart
            assert page.locator("#charts canvas").first.bounding_box()["width"] >= 600
            assert "report.html" in page.text_content("#files")
            shot = tmp_path / "page.png"
            page.screenshot(path=str(shot), full_page=True)
            if SCREENSHOT:
                shutil.copyfile(shot, SCREENSHOT)

            # cancel a running comparison
            page.fill("#seeds", "100")  # 200 runs: minutes, cancelled within seconds
            page.fill("#iterations", "100")
            page.click("#bench-btn")
            page.wait_for_function(
                "document.getElementById('job-status').textContent.includes('running')",
                timeout=60_000,
            )
            assert page.is_visible("#cancel-btn")
            page.click("#cancel-btn")
            page.wait_for_function(
                "document.getElementById('job-status').textContent.includes('cancelled')",
                timeout=60_000,
            )
            assert page.is_hidden("#cancel-btn")

            # the jobs list, one job a page
            paged = open_page(ctx, server.url + "/?jobs_page=1", outside, errors)
            paged.wait_for_selector("#job-list li")
            first = paged.text_content("#job-list")
            assert paged.locator("#job-list li").count() == 1 and "cancelled" in first
            assert paged.is_disabled("#jobs-newer") and paged.is_enabled("#jobs-older")
            paged.click("#jobs-older")
            paged.wait_for_function(
                f"document.getElementById('job-list').textContent !== {first!r}"
            )
            assert paged.is_enabled("#jobs-newer")
            assert not errors, errors
        finally:
            ctx.close()
    assert not outside, f"the page asked for outside resources: {outside}"
