"""The demo report as a reader gets it: the PDF's page count, the HTML's size and the time
headless Chromium takes to open it, against a blank page opened in the same run.

    .venv/bin/python benchmarks/bench_report.py                       # builds the demo (~5 min)
    .venv/bin/python benchmarks/bench_report.py --store STORE --out OUT [--with-studies]
    .venv/bin/python benchmarks/bench_report.py --report OUT          # an existing report

Without ``--store`` or ``--report`` it runs ``fieldkit demo --root TMP`` (the 60-run demo
campaign, its studies and its report) and measures ``TMP/reports/demo``. With ``--store`` it
runs ``fieldkit report STORE --out OUT`` (``--with-studies`` as the demo does).

Printed: the build's wall time; the PDF's pages (``pdfinfo``), its main body (the pages
before the provenance appendix, found with ``pdftotext``) and its size; the HTML's size; its
load time in headless Chromium (median of ``--repeats``): with Playwright, to the ``load``
event and to every interactive chart drawn, else ``chromium --headless --dump-dom`` wall
time; and the same for a blank page, so the load time is also a ratio that does not depend
on how busy the machine is. Targets (issue 14): main body <= 20 A4 pages, HTML <= 15 MB.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import io
import re
import shutil
import statistics
import subprocess
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from fieldkit.cli import main as cli_main

MB = 1e6
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-sync"]
DRAWN = """() => [...document.querySelectorAll('figure .chart[data-chart]')]
    .every(d => d.dataset.drawn === 'yes')"""
"""True when every interactive chart of the report is drawn (the HTML's own marker)."""


def _chromium() -> str:
    for p in ("/usr/bin/chromium", shutil.which("chromium"), shutil.which("chromium-browser")):
        if p and Path(p).is_file():
            return p
    raise SystemExit("no Chromium: apt-get install -y chromium")


def _cli(argv: list[str]) -> float:
    """Run ``fieldkit ARGV`` in this process; its wall time [s]."""
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()):
        code = cli_main(argv)
    if code != 0:
        raise SystemExit(f"fieldkit {' '.join(argv)} exited with {code}")
    return time.perf_counter() - t0


def pdf_pages(pdf: Path) -> tuple[int, int]:
    """(all pages, main-body pages: those before the page where the provenance section
    starts; all of them when it has none)."""
    info = subprocess.run(["pdfinfo", str(pdf)], capture_output=True, text=True, check=True)
    m = re.search(r"^Pages:\s+(\d+)", info.stdout, re.M)
    if m is None:
        raise SystemExit(f"pdfinfo gives no page count for {pdf}")
    n = int(m.group(1))
    text = subprocess.run(
        ["pdftotext", "-layout", str(pdf), "-"], capture_output=True, text=True, check=True
    ).stdout
    for i, page in enumerate(text.split("\f"), 1):
        if re.search(r"^\s*\d+\.\s+Provenance\s*$", page, re.M):
            return n, i - 1
    return n, n


def _median_time(run: Callable[[], float], repeats: int) -> float:
    return statistics.median(run() for _ in range(repeats))


def load_times(html: Path, blank: Path, repeats: int) -> dict[str, float]:
    """Median load times [s] of ``html`` and ``blank`` in headless Chromium."""
    exe = _chromium()
    if importlib.util.find_spec("playwright") is None:

        def dump(path: Path) -> float:
            t0 = time.perf_counter()
            subprocess.run(
                [exe, "--headless", *CHROMIUM_ARGS, "--dump-dom", path.resolve().as_uri()],
                capture_output=True,
                check=True,
                timeout=300,
            )
            return time.perf_counter() - t0

        return {
            "method": 0.0,
            "report dump-dom": _median_time(lambda: dump(html), repeats),
            "blank dump-dom": _median_time(lambda: dump(blank), repeats),
        }
    from playwright.sync_api import sync_playwright

    out: dict[str, float] = {"method": 1.0}
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=exe, args=CHROMIUM_ARGS)

        def open_page(path: Path, *, charts: bool) -> tuple[float, float]:
            page = browser.new_page(viewport={"width": 1280, "height": 900})
            t0 = time.perf_counter()
            page.goto(path.resolve().as_uri(), wait_until="load", timeout=300_000)
            t_load = time.perf_counter() - t0
            if charts:
                page.wait_for_function(DRAWN, timeout=300_000)
            t_drawn = time.perf_counter() - t0
            page.close()
            return t_load, t_drawn

        open_page(blank, charts=False)  # warm-up: the browser's own start
        rep = [open_page(html, charts=True) for _ in range(repeats)]
        bl = [open_page(blank, charts=False) for _ in range(repeats)]
        browser.close()
    out["report load"] = statistics.median(t for t, _ in rep)
    out["report drawn"] = statistics.median(t for _, t in rep)
    out["blank load"] = statistics.median(t for t, _ in bl)
    return out


def main() -> None:
    """Build (or take) the report and print the figures."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    src = ap.add_mutually_exclusive_group()
    src.add_argument("--store", type=Path, help="a run store to report on (default: the demo)")
    src.add_argument("--report", type=Path, help="an existing report folder to measure")
    ap.add_argument("--out", type=Path, help="report folder for --store (default: a temp dir)")
    ap.add_argument("--with-studies", action="store_true", help="with --store: add the studies")
    ap.add_argument("--repeats", type=int, default=3, help="timed loads per page (median)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        build_s = float("nan")
        if args.report is not None:
            out = args.report
            what = f"existing report {out}"
        elif args.store is not None:
            out = args.out or Path(tmp) / "report"
            argv = ["report", str(args.store), "--out", str(out)]
            argv += ["--with-studies"] if args.with_studies else []
            build_s = _cli(argv)
            what = "fieldkit " + " ".join(argv)
        else:
            build_s = _cli(["demo", "--root", tmp])
            out = Path(tmp) / "reports" / "demo"
            what = "fieldkit demo (60 runs, studies, report)"
        pdf, html = out / "report.pdf", out / "report.html"
        for p in (pdf, html):
            if not p.is_file():
                raise SystemExit(f"{p} is missing: is {out} a fieldkit report folder?")
        blank = Path(tmp) / "blank.html"
        blank.write_text(
            "<!DOCTYPE html><html><head><title>blank</title></head><body></body></html>"
        )
        pages, body = pdf_pages(pdf)
        pdf_mb, html_mb = pdf.stat().st_size / MB, html.stat().st_size / MB
        times = load_times(html, blank, args.repeats)
    print(what)
    if build_s == build_s:
        print(f"  build wall time          {build_s:8.1f} s")
    print(f"  PDF pages                {pages:8d}   (main body {body}, target <= 20)")
    print(f"  PDF size                 {pdf_mb:8.2f} MB")
    print(f"  HTML size                {html_mb:8.2f} MB (target <= 15)")
    if times.pop("method"):
        base = times["blank load"]
        how = f"(Playwright, median of {args.repeats})"
        print(f"  blank page load          {base * 1e3:8.0f} ms  {how}")
        for k in ("report load", "report drawn"):
            print(f"  {k:<24} {times[k] * 1e3:8.0f} ms  = {times[k] / base:6.1f} x blank")
    else:
        base = times["blank dump-dom"]
        print(f"  blank page --dump-dom    {base * 1e3:8.0f} ms  (median of {args.repeats})")
        t = times["report dump-dom"]
        print(f"  report --dump-dom        {t * 1e3:8.0f} ms  = {t / base:6.1f} x blank")


if __name__ == "__main__":
    main()
