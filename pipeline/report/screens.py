"""First-viewport screenshots of the report pages with headless Chromium.

``python -m pipeline report --screenshots`` writes ``reports/screens/<page>.png``: what a
reader sees at 1400 x 900 before scrolling (not tracked by git). Chromium is run once per page
with its own throw-away profile; no network is needed (the pages are files).
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from pathlib import Path

from pipeline.errors import InputError

CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome")
VIEWPORT = (1400, 900)


def find_chromium() -> str:
    """The Chromium executable; a user error naming the fix when there is none."""
    for name in CHROMIUM_NAMES:
        found = shutil.which(name) or (
            f"/usr/bin/{name}" if Path(f"/usr/bin/{name}").is_file() else None
        )
        if found:
            return found
    raise InputError(
        "--screenshots",
        "",
        "a headless Chromium on the PATH (apt-get install chromium)",
        "none of " + ", ".join(CHROMIUM_NAMES),
    )


def screenshot(page: Path, target: Path, chromium: str, viewport=VIEWPORT) -> Path:
    """The first viewport of ``page`` (an HTML file) as PNG at ``target``."""
    target.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="chromium-") as profile:
        done = subprocess.run(
            [
                chromium,
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--hide-scrollbars",
                "--no-first-run",
                "--disable-extensions",
                "--disable-background-networking",
                f"--user-data-dir={profile}",
                f"--window-size={viewport[0]},{viewport[1]}",
                f"--screenshot={target}",
                page.resolve().as_uri(),
            ],
            capture_output=True,
            text=True,
            timeout=120,
            check=False,
        )
    if done.returncode != 0 or not target.is_file():
        raise RuntimeError(f"chromium failed on {page}: {done.stderr.strip()[-300:]}")
    return target


def screenshot_pages(pages: dict[str, Path], folder: Path) -> list[Path]:
    """Screenshot each existing page (name -> index.html) into ``folder/<name>.png``."""
    missing = [str(p) for p in pages.values() if not p.is_file()]
    if missing:
        raise InputError(
            missing[0], "", "a written report page (run the pipeline first)", "no such file"
        )
    chromium = find_chromium()
    return [screenshot(page, folder / f"{name}.png", chromium) for name, page in pages.items()]
