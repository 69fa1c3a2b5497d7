"""The page in a real browser: headless Debian Chromium driven by Playwright.

It opens `/`, plans on the default track and finds the path drawn, then starts a small
comparison and reads its results table. No request may leave the server (the page works
offline). Without /usr/bin/chromium the test is skipped, except in CI (CI=true), where a
missing browser is a failure: `.ci/run` installs it.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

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


def test_plan_and_compare_in_the_browser(server, tmp_path):
    need_browser()
    from playwright.sync_api import sync_playwright

    outside: list[str] = []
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
            page = ctx.new_page()
            errors: list[str] = []
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(server.url + "/")
            page.fill("#token", TOKEN)
            page.dispatch_event("#token", "change")
            page.wait_for_selector("#track-select option[value='aer1217']", state="attached")
            page.wait_for_function(
                "document.getElementById('track-info').textContent.includes('gates')"
            )
            assert path_pixels(page, "top", (31, 119, 180)) == 0  # nothing drawn yet
            page.fill("#iterations", "300")
            page.click("#plan-btn")
            page.wait_for_selector("#top[data-paths='1']", timeout=60_000)
            assert "planned in" in page.text_content("#plan-status")
            # biased-rrtstar is the first planner: its path is drawn in the first colour
            assert path_pixels(page, "top", (31, 119, 180)) > 200
            assert path_pixels(page, "view3d", (31, 119, 180)) > 200
            assert "yes" in page.text_content("#plan-table")

            page.check("#planner-list input[value='ompl-rrtconnect']")
            page.fill("#seeds", "1")
            page.fill("#iterations", "200")
            page.click("#bench-btn")
            page.wait_for_selector("#results-table tr:nth-child(3)", timeout=90_000)
            table = page.text_content("#results-table")
            assert "biased-rrtstar" in table and "ompl-rrtconnect" in table
            page.wait_for_selector("#plots img", timeout=30_000)
            assert "report.html" in page.text_content("#files")
            shot = tmp_path / "page.png"
            page.screenshot(path=str(shot), full_page=True)
            if SCREENSHOT:
                shutil.copyfile(shot, SCREENSHOT)
            assert Path(shot).stat().st_size > 10_000
            assert not errors, errors
        finally:
            ctx.close()
    assert not outside, f"the page asked for outside resources: {outside}"
