"""The HTML report in a real browser (headless Chromium through Playwright): it opens from
file:// with no console error and no network request, draws its charts, sorts and filters a
run table, opens a run's panel from its link and lays out at 1280 px and 390 px wide.

One page is loaded for the module (Plotly.js parses once); the screenshots are saved in the
test's output folder and their paths printed.
"""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image

from tests.report.report_helpers import Built

sync_api = pytest.importorskip("playwright.sync_api", reason="pip install playwright")

CHROMIUM = next(
    (
        p
        for p in ("/usr/bin/chromium", *map(shutil.which, ("chromium", "chromium-browser")))
        if p and Path(p).is_file()
    ),
    None,
)
pytestmark = pytest.mark.skipif(
    CHROMIUM is None, reason="no Chromium (/usr/bin/chromium): apt-get install -y chromium"
)
ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--disable-quic",
]
DRAWN = """() => [...document.querySelectorAll('figure .chart[data-chart]')]
    .every(d => d.dataset.drawn === 'yes')"""


class Page:
    """The loaded report page and what the browser logged while loading it."""

    def __init__(self, page: Any, errors: list[str], requests: list[str]) -> None:
        self.page = page
        self.errors = errors
        self.requests = requests


@pytest.fixture(scope="module")
def report(built: Built) -> Iterator[Page]:
    with sync_api.sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        page = browser.new_page(viewport={"width": 1280, "height": 900})
        errors: list[str] = []
        requests: list[str] = []
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(f"page error: {e}"))
        page.on("requestfailed", lambda r: errors.append(f"request failed: {r.url[:80]}"))
        page.on("request", lambda r: requests.append(r.url))
        page.on("dialog", lambda d: (errors.append(f"dialog: {d.message}"), d.dismiss()))
        page.goto(built.paths.html.resolve().as_uri(), wait_until="load", timeout=60_000)
        page.wait_for_function(DRAWN, timeout=60_000)
        yield Page(page, errors, requests)
        browser.close()


def test_opens_offline_without_errors(report: Page) -> None:
    assert report.errors == []
    outside = [u[:80] for u in report.requests if not u.startswith(("file:", "data:", "about:"))]
    assert outside == []
    # the hostile operator note (<script>alert(...)) is text: no dialog opened
    assert report.page.locator('text=alert("pwned")').count() >= 1


def test_every_chart_is_drawn_as_svg(report: Page) -> None:
    charts = report.page.evaluate(
        """() => [...document.querySelectorAll('figure .chart[data-chart]')].map(d => ({
            id: d.id,
            svgs: d.querySelectorAll('svg.main-svg').length,
            paths: d.querySelectorAll('svg.main-svg path').length,
            w: d.getBoundingClientRect().width,
            img: getComputedStyle(d.closest('figure').querySelector('img.static')).display
        }))"""
    )
    ids = {c["id"] for c in charts}
    assert {"chart-fig14", "chart-psd", "chart-attenuation"} <= ids
    for c in charts:
        assert c["svgs"] > 0, c
        assert c["paths"] > 10, c
        assert c["w"] > 500, c
        assert c["img"] == "none", c  # the PNG is for print and for no-script readers
    # no WebGL: every trace is an SVG path
    assert report.page.locator("canvas.gl-canvas").count() == 0


def _column(report: Page, table: str, name: str) -> list[str]:
    return report.page.evaluate(
        """([table, name]) => {
            const t = document.querySelector('#table-' + table + ' table');
            const heads = [...t.tHead.rows[0].cells].map(c => c.textContent.trim());
            const i = heads.indexOf(name);
            return [...t.tBodies[0].rows].filter(r => !r.hidden)
                .map(r => r.cells[i].textContent.trim());
        }""",
        [table, name],
    )


def test_sort_and_filter_the_run_table(report: Page, built: Built) -> None:
    page = report.page
    col = "speed mean [m/s]"
    head = page.locator("#table-runs thead th", has_text=col)
    head.locator("button.sort").click()
    assert head.get_attribute("aria-sort") == "ascending"
    asc = [float(v) for v in _column(report, "runs", col) if v != "-"]
    assert len(asc) >= len(built.runs) - 1
    assert asc == sorted(asc)
    head.locator("button.sort").click()
    assert head.get_attribute("aria-sort") == "descending"
    desc = [float(v) for v in _column(report, "runs", col) if v != "-"]
    assert desc == sorted(asc, reverse=True)
    box = page.locator("#table-runs input.table-filter")
    box.fill("afsa-bp-ts")
    shown = _column(report, "runs", "run_id")
    n_afsa = sum(r.meta.controller == "afsa-bp-ts" for r in built.runs)
    assert len(shown) == n_afsa
    assert all("afsa-bp-ts" in s for s in shown)
    assert page.locator("#table-runs .table-tools .count").inner_text() == (
        f"{n_afsa} of {len(built.runs)} rows"
    )
    box.fill("")
    assert len(_column(report, "runs", "run_id")) == len(built.runs)


def test_a_run_link_opens_its_panel_and_draws_its_traces(report: Page, built: Built) -> None:
    page = report.page
    rid = built.selection.selected["passive"]
    link = page.locator("#table-runs a.run-link", has_text=rid)
    href = link.get_attribute("href")
    assert href is not None
    panel = page.locator(f"details{href}")
    assert panel.evaluate("d => d.open") is False
    link.click()
    page.wait_for_function(
        "sel => document.querySelector(sel + ' .chart').dataset.drawn === 'yes'",
        arg=href,
        timeout=30_000,
    )
    assert panel.evaluate("d => d.open") is True
    assert page.evaluate("() => location.hash") == href
    paths = panel.locator(".chart svg.main-svg path").count()
    assert paths > 10
    assert "best-matched" in panel.locator("summary").inner_text()
    # the other panels' charts stay undrawn (drawn on opening)
    undrawn = page.locator("details.run-panel .chart:not([data-drawn])").count()
    assert undrawn == len(built.runs) - 1
    assert report.errors == []


def test_screenshots_at_1280_and_390_px(report: Page, tmp_path: Path) -> None:
    page = report.page
    page.evaluate("() => history.replaceState(null, '', location.pathname)")  # drop the #run-...
    shots = {}
    for width in (1280, 390):
        page.set_viewport_size({"width": width, "height": 1600})
        page.wait_for_timeout(300)  # Plotly's responsive relayout
        page.evaluate("() => window.scrollTo(0, 0)")
        assert page.evaluate("() => document.documentElement.scrollWidth") <= width
        path = tmp_path / f"report-{width}px.png"
        page.screenshot(path=str(path))
        img = np.asarray(Image.open(path).convert("L"), dtype=float)
        assert img.shape[1] == width
        assert img.std() > 5.0  # text, tables and charts, not a blank page
        shots[width] = path
        fig = page.locator("#figure-fig14")
        fig.scroll_into_view_if_needed()
        fig.screenshot(path=str(tmp_path / f"fig14-{width}px.png"))
        box = page.locator("#chart-fig14").bounding_box()
        svg = page.locator("#chart-fig14 svg.main-svg").first.bounding_box()
        assert box is not None
        assert svg is not None
        assert box["width"] <= width
        assert box["height"] >= svg["height"] - 1  # the chart's box holds it: no overlap
    print(f"screenshots in {tmp_path}: " + ", ".join(p.name for p in shots.values()))
    assert report.errors == []


def test_print_style_shows_the_static_figures(report: Page) -> None:
    page = report.page
    page.emulate_media(media="print")
    try:
        shown = page.evaluate(
            """() => ({
                charts: [...document.querySelectorAll('figure .chart')]
                    .map(d => getComputedStyle(d).display),
                pngs: [...document.querySelectorAll('figure.has-chart img.static')]
                    .map(i => getComputedStyle(i).display),
                filters: [...document.querySelectorAll('.table-tools')]
                    .map(t => getComputedStyle(t).display),
                nav: getComputedStyle(document.querySelector('nav')).display
            })"""
        )
    finally:
        page.emulate_media(media="screen")
    assert shown["charts"]
    assert set(shown["charts"]) == {"none"}
    assert shown["pngs"]
    assert set(shown["pngs"]) == {"block"}
    assert set(shown["filters"]) == {"none"}
    assert shown["nav"] == "none"
