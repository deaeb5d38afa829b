"""The HTML report of a batch: results/index.html and each run's report.html, readable
offline (every link and image resolves to a file beside it)."""
from __future__ import annotations

import shutil
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path

import pytest
from master_helpers import vertical

ROOT = Path(__file__).resolve().parents[1]


class _Refs(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.refs: list[str] = []
        self.text: list[str] = []

    def handle_starttag(self, tag, attrs):
        self.refs += [v for k, v in attrs if k in ("href", "src") and v]

    def handle_data(self, data):
        self.text.append(data)


def _parse(page: Path) -> _Refs:
    p = _Refs()
    p.feed(page.read_text(encoding="utf-8"))
    return p


@pytest.fixture(scope="module")
def batch(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("html")
    files = [vertical(tmp, "climb", duration=0.6), vertical(tmp, "slips", mu=0.3, duration=0.6, start=1.9,
                                                            extra='[expect]\nwhy = "mu 0.3 is too little"\n'
                                                                  'no_slip = false\nclimbs = false\n'
                                                                  'velocity_tracking = false\n')]
    out = tmp / "runs"
    proc = subprocess.run([sys.executable, "-m", "cosim", "run", *map(str, files), "--out", str(out),
                           "--workers", "1"], cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode in (0, 1), proc.stderr
    assert f"report: {out / 'index.html'}" in proc.stdout
    return out


def test_the_index_links_every_run_and_every_link_resolves(batch):
    index = _parse(batch / "index.html")
    assert {"climb/report.html", "slips/report.html"} <= set(index.refs)
    text = " ".join(index.text)
    assert "scenarios as expected" in text and "Why each FAIL failed" in text
    for page in [batch / "index.html", *batch.glob("*/report.html")]:
        for ref in _parse(page).refs:
            assert (page.parent / ref).is_file(), f"{page}: {ref} does not resolve"


def test_a_run_page_shows_its_checks_causes_and_plots(batch):
    page = _parse(batch / "slips" / "report.html")
    text = " ".join(page.text)
    assert "mu 0.3 is too little" in text and "no_slip" in text and "short of friction" in text
    plots = sorted(p.name for p in (batch / "slips").glob("*.png"))
    assert plots and set(plots) <= set(page.refs)


@pytest.mark.skipif(not (shutil.which("chromium") or shutil.which("chromium-browser")),
                    reason="headless Chromium is not installed (Debian: apt install chromium)")
def test_chromium_renders_the_index(batch):
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    dom = subprocess.run([str(exe), "--headless", "--no-sandbox", "--disable-gpu", "--dump-dom",
                          (batch / "index.html").as_uri()], capture_output=True, text=True, timeout=120)
    assert dom.returncode == 0 and "scenarios as expected" in dom.stdout
