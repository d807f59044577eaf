"""A real browser renders the report: headless Chromium, screenshot not blank, no JS errors.

Without a Chromium binary these tests skip, unless AVERAGE_ACTIONS_REQUIRE_BROWSER=1 (then
they fail). The binary: $AVERAGE_ACTIONS_CHROMIUM, else ``chromium`` (Debian's package),
``chromium-browser``, ``google-chrome`` on PATH. The screenshot of the sample report is kept as
``out/report/report.png``.
"""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest

from report_helpers import make_result, parse_html
from tests.pngs import decode_png

from addon.report import write_report

REPO = Path(__file__).resolve().parents[2]
OUT = REPO / "out" / "report"
WIDTH, HEIGHT = 1280, 2000

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-quic",
         "--disable-extensions", "--disable-default-apps", "--mute-audio", "--hide-scrollbars",
         "--enable-logging=stderr", "--v=0"]
JS_ERROR = re.compile(r"Uncaught|ERROR:CONSOLE|console\(\d+\).*error|SyntaxError|ReferenceError|"
                      r"TypeError", re.IGNORECASE)
NET = re.compile(r"net::ERR_|Failed to load resource", re.IGNORECASE)


def chromium() -> str | None:
    env = os.environ.get("AVERAGE_ACTIONS_CHROMIUM")
    if env:
        return env
    for name in ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable"):
        path = shutil.which(name)
        if path:
            return path
    return None


@pytest.fixture(scope="module")
def browser():
    from tests.data_paths import require

    exe = chromium()
    require("BROWSER", exe is not None, "no Chromium binary found: install Debian's `chromium` "
                                        "package or set AVERAGE_ACTIONS_CHROMIUM")
    return exe


def run_browser(exe, url, *extra, timeout=180):
    """Run headless Chromium once; returns (returncode, stdout, stderr)."""
    with tempfile.TemporaryDirectory(prefix="aa-chromium-") as profile:
        cmd = [exe, *FLAGS, f"--user-data-dir={profile}", *extra, url]
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    return p.returncode, p.stdout, p.stderr


def js_errors(stderr: str) -> list:
    """Console/JS errors and failed loads; Chromium's own D-Bus/GPU chatter is ignored."""
    return [line for line in stderr.splitlines() if JS_ERROR.search(line) or NET.search(line)]


def screenshot(exe, page: Path, png: Path, height=HEIGHT):
    png.parent.mkdir(parents=True, exist_ok=True)
    if png.exists():
        png.unlink()
    code, out, err = run_browser(exe, page.resolve().as_uri(), f"--screenshot={png}",
                                 f"--window-size={WIDTH},{height}")
    assert png.is_file(), f"no screenshot (exit {code}):\n{err[-2000:]}"
    return err


def assert_not_blank(png: Path, min_fraction=0.10):
    img = decode_png(png.read_bytes())[..., :3].astype(int)
    assert img.shape[:2] == (HEIGHT, WIDTH), img.shape
    # the most common colour is the background; count pixels clearly different from it
    flat = img.reshape(-1, 3)
    colours, counts = np.unique(flat[:: 7], axis=0, return_counts=True)
    bg = colours[np.argmax(counts)]
    differ = np.abs(flat - bg).sum(axis=1) > 30
    assert differ.mean() >= min_fraction, f"only {differ.mean():.1%} non-background pixels"
    # and several distinct colours (text, charts, heatmap), not one flat fill
    assert len(colours) > 50
    # every band of the page holds something (no blank lower half)
    bands = differ.reshape(HEIGHT, WIDTH).mean(axis=1).reshape(10, -1).mean(axis=1)
    assert (bands > 0.01).all(), bands


def dump_dom(exe, url):
    code, out, err = run_browser(exe, url, "--dump-dom", "--window-size=1280,2000")
    assert code == 0, err[-2000:]
    return out, err


def test_sample_report_renders_in_chromium(browser, sample_report):
    page = sample_report["page"]
    png = OUT / "report.png"
    err = screenshot(browser, page, png)
    assert not js_errors(err), js_errors(err)
    assert_not_blank(png)


def test_sample_report_script_runs_and_sorts(browser, sample_report):
    page = sample_report["page"]
    m = sample_report["metrics"]
    dom, err = dump_dom(browser, page.resolve().as_uri() + "#sort=mean-desc")
    assert not js_errors(err), js_errors(err)
    assert 'data-js="ready"' in dom  # the script ran to its end
    tree = parse_html_lenient(dom)
    rows = tree.find("table", id="bone-table").find("tbody").find_all("tr")
    shown = [r.attrs["data-bone"] for r in rows]
    expected = [m["bones"][b] for b in sorted(range(len(m["bones"])),
                                               key=lambda b: -m["bone_mean"][b])]
    assert shown == expected
    th = tree.find("th", data_key="mean")
    assert th.attrs.get("aria-sort") == "descending"


def parse_html_lenient(dom: str):
    """Chromium's serialisation closes <svg> children its own way: strip svg before parsing."""
    dom = re.sub(r"<svg\b.*?</svg>", "", dom, flags=re.S)
    return parse_html(dom)


@pytest.mark.parametrize("case", ["not-converged", "one-take", "one-bone", "whole-body"])
def test_edge_case_reports_render(browser, tmp_path, case):
    kw = {"not-converged": dict(converged=False, iterations=1), "one-take": dict(K=1),
          "one-bone": dict(B=1, bones=["Hips"]), "whole-body": dict(mode="whole-body")}[case]
    base = dict(K=4, B=6, L=60)
    base.update(kw)
    page = write_report(tmp_path, make_result(**base))
    png = tmp_path / "shot.png"
    err = screenshot(browser, page, png)
    assert not js_errors(err), js_errors(err)
    img = decode_png(png.read_bytes())[..., :3].astype(int).reshape(-1, 3)
    assert (np.abs(img - img[0]).sum(axis=1) > 30).mean() > 0.02


def test_browser_errors_are_detected(browser, tmp_path):
    """The error check can fail: a page with a broken script is caught."""
    page = tmp_path / "broken.html"
    page.write_text("<!DOCTYPE html><html><body><p>broken</p><script>notDefined();</script>"
                    "</body></html>")
    err = screenshot(browser, page, tmp_path / "broken.png")
    assert js_errors(err)
