"""Open a flexplan report in headless Chromium, offline, and save a screenshot.

    python benchmarks/screenshot_report.py OUTDIR/report.html [-o shot.png]
        [--width 1280] [--height 2000]

Chromium runs with networking off (no background networking, component updates or
sync, and a fresh profile), so the screenshot also shows that the page renders
without loading anything. Exit codes: 0 ok, 2 bad arguments or no Chromium, 1 the
browser failed or wrote no PNG.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

#: Names the Chromium binary goes by (Debian: chromium; others: chromium-browser, chrome).
BROWSERS = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
#: Seconds the browser may take to render the page.
TIMEOUT_S = 120


def find_browser() -> str | None:
    """Path of a Chromium-family browser on PATH, or None."""
    return next((p for p in map(shutil.which, BROWSERS) if p), None)


def screenshot(page: Path, out: Path, width: int = 1280, height: int = 2000,
               browser: str | None = None) -> Path:
    """Render ``page`` in headless Chromium and write a ``width`` x ``height`` PNG to ``out``."""
    exe = browser or find_browser()
    if exe is None:
        raise FileNotFoundError("no Chromium found (apt-get install chromium)")
    with tempfile.TemporaryDirectory(prefix="flexplan-chromium-") as profile:
        cmd = [exe, "--headless", "--no-sandbox", "--disable-gpu",
               "--disable-background-networking", "--disable-component-update",
               "--disable-sync", "--no-first-run", "--hide-scrollbars",
               f"--user-data-dir={profile}", f"--screenshot={out.resolve()}",
               f"--window-size={width},{height}", page.resolve().as_uri()]
        out.unlink(missing_ok=True)
        run = subprocess.run(cmd, capture_output=True, text=True, timeout=TIMEOUT_S,
                             check=False)
    if not out.is_file() or out.read_bytes()[:8] != b"\x89PNG\r\n\x1a\n":
        raise RuntimeError(f"chromium wrote no PNG (exit {run.returncode}): "
                           f"{run.stderr.strip().splitlines()[-1:] or ''}")
    return out


def main(argv: list[str] | None = None) -> int:
    """Command line: see the module docstring."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("page", type=Path, help="report.html")
    ap.add_argument("-o", "--output", type=Path, default=Path("report-screenshot.png"))
    ap.add_argument("--width", type=int, default=1280)
    ap.add_argument("--height", type=int, default=2000)
    args = ap.parse_args(argv)
    if not args.page.is_file():
        print(f"screenshot_report: {args.page}: not found", file=sys.stderr)
        return 2
    try:
        path = screenshot(args.page, args.output, args.width, args.height)
    except FileNotFoundError as exc:
        print(f"screenshot_report: {exc}", file=sys.stderr)
        return 2
    except (RuntimeError, subprocess.TimeoutExpired) as exc:
        print(f"screenshot_report: {exc}", file=sys.stderr)
        return 1
    print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
