"""The analyze HTML report is a document: rendered in headless Chromium, with real tables,
headings from titles, a header naming what was run, and no broken image."""

from __future__ import annotations

import base64
import json
import re
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import pytest
from helpers.flights import write_px4_circle_flight
from helpers.timing import scaled_s
from typer.testing import CliRunner

from quadtune import __version__
from quadtune.cli import app

REPO = Path(__file__).resolve().parents[2]
CIRCLE = REPO / "configs" / "thesis_circle.yaml"
runner = CliRunner()

#: Run in the page once it has loaded: what a reader would see, as JSON in <pre id=qt-check>.
_CHECK = """
<script>
window.addEventListener('load', () => {
  const imgs = [...document.images];
  const tables = [...document.querySelectorAll('table')];
  const out = {
    images: imgs.length,
    broken: imgs.filter(i => !i.complete || i.naturalWidth === 0).map(i => i.alt),
    tables: tables.length,
    tables_with_cells: tables.filter(t => t.rows.length > 1 && t.querySelector('th')
                                      && t.querySelector('td')).length,
    table_display: [...new Set(tables.map(t => getComputedStyle(t).display))],
    h2: [...document.querySelectorAll('h2')].map(h => h.textContent),
    summary_top: document.getElementById('summary').getBoundingClientRect().top,
    guarantee_bottom: [...document.querySelectorAll('#summary table')].pop()
                        .getBoundingClientRect().bottom,
    height: document.body.scrollHeight,
  };
  const pre = document.createElement('pre');
  pre.id = 'qt-check';
  pre.textContent = JSON.stringify(out);
  document.body.appendChild(pre);
});
</script>
"""


def _chromium() -> str:
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        pytest.skip("chromium is not installed (.ci/run installs it)")
    return exe


class _Tags(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.tags: list[str] = []
        self.imgs: list[dict[str, str | None]] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.tags.append(tag)
        if tag == "img":
            self.imgs.append(dict(attrs))


@pytest.fixture(scope="module")
def report(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("report")
    log = write_px4_circle_flight(d / "circle.ulg")
    res = runner.invoke(app, ["analyze", str(log), "-c", str(CIRCLE), "--html", str(d / "r.html")])
    assert res.exit_code == 0, res.output
    return d / "r.html"


def test_report_structure(report) -> None:
    text = report.read_text(encoding="utf-8")
    assert "<pre>" not in text.split("<details", 1)[0], "no terminal text in <pre>"
    p = _Tags()
    p.feed(text)
    assert p.tags.count("table") >= 10 and p.tags.count("th") > 30 and "caption" in p.tags
    for img in p.imgs:
        src = img["src"] or ""
        assert src.startswith("data:image/png;base64,")
        assert base64.b64decode(src.split(",", 1)[1])[:8] == b"\x89PNG\r\n\x1a\n"
        assert img["alt"] and "_" not in img["alt"]  # a title, not a file name
    assert "quadtune analyze" in text.split("</header>", 1)[0]
    # the run and the parameters come last, collapsed, after the plots
    run = text.split("<section id='run'>", 1)[1]
    assert text.index("<section id='run'>") > text.index("<h2>Plots</h2>")
    for needle in (f">{__version__}<", "v1.15", "MPC_XY_VEL_MAX", "k_f:"):
        assert needle in run, needle
    assert run.count("<details>") == 3
    for h3 in ("Laps (3 complete)", "Transient against the guarantee", "OFFBOARD 6.0"):
        assert f"<h3>{h3}" in text
    assert "complete, starts in the transient" not in text  # the laps start on the trajectory
    # one sign convention, labelled as the values are; no -0.0, no empty section
    assert "Setpoint - actual" not in text and "E = actual - setpoint" in text
    assert not re.search(r"[>( ]-0\.0+\b(?!\d)", text)
    assert "<td>0</td><td>-</td>" not in text  # no 0-sample row


def test_report_renders_in_headless_chromium(report, tmp_path) -> None:
    exe = _chromium()
    page = tmp_path / "page.html"
    page.write_text(report.read_text(encoding="utf-8").replace("</body>", _CHECK + "</body>"))
    common = [
        exe,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        f"--user-data-dir={tmp_path / 'p'}",
    ]
    dom = subprocess.run(
        [*common, "--window-size=1200,900", "--virtual-time-budget=10000", "--dump-dom",
         page.as_uri()],
        capture_output=True, text=True, timeout=scaled_s(120.0), check=True,
    ).stdout  # fmt: skip
    found = re.search(r'<pre id="qt-check">(.*?)</pre>', dom, re.S)
    assert found, dom[-2000:]
    seen = json.loads(found.group(1).replace("&quot;", '"').replace("&amp;", "&"))
    assert seen["images"] == 7 and seen["broken"] == []
    assert seen["tables"] == seen["tables_with_cells"] >= 10
    assert seen["table_display"] == ["table"]
    assert seen["h2"][0] == "Summary" and seen["h2"][-1] == "Run and parameters"
    assert "Plots" in seen["h2"] and seen["height"] > 3000
    # the first screen (1200 x 900) is the summary: headline, laps and guarantee
    assert seen["summary_top"] < 200 and seen["guarantee_bottom"] < 900, seen
    shot = tmp_path / "shot.png"
    subprocess.run(
        [*common, "--window-size=1200,900", f"--screenshot={shot}", report.as_uri()],
        capture_output=True, timeout=scaled_s(120.0), check=True,
    )  # fmt: skip
    assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and shot.stat().st_size > 20_000
    shutil.copy(shot, report.parent / "first_screen.png")  # kept beside the report to look at
