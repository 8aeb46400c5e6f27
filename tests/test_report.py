"""``flexplan report``: one self-contained HTML page that loads nothing from the network.

Built for the linear 2D drape (paper Fig. 9), which is infeasible, and for a copy with
setpoint streams added; opened in headless Chromium when it is installed.
"""

from __future__ import annotations

import base64
import importlib.util
import json
import re
import struct
from html.parser import HTMLParser
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from flexplan.config import load_problem
from flexplan.pipeline import run_plan
from tests.cli_helpers import add_setpoints
from tests.cli_helpers import invoke as _invoke

ROOT = Path(__file__).resolve().parent.parent
KIT_2D = (ROOT / "molds" / "krogh2019-2d.yaml", ROOT / "plies" / "krogh2019-2d.yaml")
SCREENSHOT = ROOT / "benchmarks" / "screenshot_report.py"


class Page(HTMLParser):
    """Collects every URL-bearing attribute, the images and the tables of a page."""

    def __init__(self) -> None:
        super().__init__()
        self.urls: list[tuple[str, str, str]] = []
        self.images: list[dict[str, str | None]] = []
        self.tags: list[str] = []
        self.tables = 0

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.tags.append(tag)
        self.tables += tag == "table"
        for name, value in attrs:
            if name in ("src", "href", "srcset", "poster", "data", "action", "formaction"):
                self.urls.append((tag, name, value or ""))
        if tag == "img":
            self.images.append(dict(attrs))


def png_size(data: bytes) -> tuple[int, int]:
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


@pytest.fixture(scope="module")
def plan_2d(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("r2d") / "out"
    run_plan(load_problem(*KIT_2D), out, strategy="linear")
    return out


@pytest.fixture(scope="module")
def timed_2d(plan_2d: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The same plan with setpoint streams (straight mode) written as the pipeline does."""
    return add_setpoints(plan_2d, tmp_path_factory.mktemp("rt2d") / "out")


@pytest.fixture(scope="module")
def report_2d(timed_2d: Path) -> Path:
    from flexplan.report import write_report

    return write_report(timed_2d, [0, 11, 36, 44])


def test_report_is_self_contained(report_2d: Path) -> None:
    text = report_2d.read_text(encoding="utf-8")
    page = Page()
    page.feed(text)
    for tag, attr, url in page.urls:
        assert url.startswith(("data:image/png;base64,", "#")), (tag, attr, url[:80])
    assert not {"script", "link", "iframe", "object", "embed", "base"} & set(page.tags)
    lowered = text.lower()
    assert "@import" not in lowered and "url(" not in lowered and "@font-face" not in lowered


def test_report_embeds_every_figure_as_a_png(report_2d: Path) -> None:
    page = Page()
    page.feed(report_2d.read_text(encoding="utf-8"))
    names = sorted(p.name for p in (report_2d.parent / "figures").glob("*.png"))
    assert len(page.images) == len(names) == 7
    for img in page.images:
        src = img["src"] or ""
        data = base64.b64decode(src.split(",", 1)[1], validate=True)
        assert png_size(data) == (int(img["width"] or 0), int(img["height"] or 0))


def test_report_has_quality_settings_iterations_warnings_inputs(report_2d: Path,
                                                                  timed_2d: Path) -> None:
    text = report_2d.read_text(encoding="utf-8")
    plan = json.loads((timed_2d / "plan.json").read_text())
    for heading in ("Quality", "Warnings and back-tracking", "Figures", "Grippers",
                    "Per-iteration diagnostics", "Trajectory", "Settings", "Input files"):
        assert f">{heading}</h2>" in text
    segments = plan["quality"]["max_contact_segments"]
    assert segments >= 2  # the linear 2D drape makes a second segment (Fig. 9)
    assert f"max contact segments</td><td>{segments}</td>" in text
    # One diagnostics row per waypoint, k = 0 .. 44.
    rows = re.findall(r"<tr(?: class=\"\w*\")?><td class=\"l\">(\d+)</td><td class=\"l\">"
                      r"(?:start|linear)</td>", text)
    assert [int(k) for k in rows] == list(range(len(plan["waypoints"])))
    assert "a second contact segment first appeared at iteration 36" in text
    assert "no recovery (back-tracking) events" in text
    assert "c_dist_mold" in text and "move_limit" in text
    assert "krogh2019-2d.yaml" in text and "EI: 1.0e-5" in text  # the ply file, embedded
    assert plan["input_sha256"] in text


def test_report_of_an_infeasible_plan_says_there_are_no_setpoints(plan_2d: Path,
                                                                    tmp_path: Path) -> None:
    code, out, err = _invoke("report", str(plan_2d), "-o", str(tmp_path / "r.html"),
                             "--iterations", "0,44", "--quiet")
    assert code == 0, err
    assert Path(out.strip()) == tmp_path / "r.html"
    text = (tmp_path / "r.html").read_text(encoding="utf-8")
    assert "none: the plan is infeasible, no setpoints written" in text
    assert '<span class="status infeasible">infeasible</span>' in text


def test_report_into_a_missing_folder_exit_2(plan_2d: Path, tmp_path: Path) -> None:
    target = tmp_path / "no" / "such" / "r.html"
    code, _, err = _invoke("report", str(plan_2d), "-o", str(target), "--iterations", "0")
    assert code == 2
    assert err.strip() == f"flexplan: error: {target}: cannot write (no such folder)"


def _screenshot_module() -> Any:
    """``benchmarks/screenshot_report.py``, loaded by path (benchmarks is no package)."""
    spec = importlib.util.spec_from_file_location("screenshot_report", SCREENSHOT)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_report_renders_in_headless_chromium(report_2d: Path, tmp_path: Path) -> None:
    """The page opens offline in Chromium and the screenshot is not blank."""
    shot = _screenshot_module()
    if shot.find_browser() is None:
        pytest.skip("Chromium is not installed (apt-get install chromium)")
    out = shot.screenshot(report_2d, tmp_path / "shot.png", width=1280, height=1600)
    assert png_size(out.read_bytes()) == (1280, 1600)
    from PIL import Image

    pixels = np.asarray(Image.open(out).convert("L"), dtype=float)
    assert pixels.std() > 10.0  # text, tables and figures, not an empty page
