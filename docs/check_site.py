"""Check a built documentation site: every public name of ``armfuzzy`` is in the API reference,
and the top pages open in headless Chromium with no console error and a page that is not blank.

Usage: ``python docs/check_site.py SITE_DIR`` (exit 1 naming what is wrong).
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image

import armfuzzy

TOP_PAGES = ("index", "own-arm", "controllers", "studies", "design", "api")


def missing_from_reference(site: Path) -> list[str]:
    """Public names of ``armfuzzy`` (``__all__``) that the generated index does not list."""
    index = (site / "genindex.html").read_text()
    return [name for name in armfuzzy.__all__ if name not in index]


def page_problems(site: Path, page: str, chromium: str) -> list[str]:
    """Console errors of ``page`` and whether its screenshot is blank."""
    problems = []
    with tempfile.TemporaryDirectory() as tmp:
        shot = Path(tmp) / "page.png"
        done = subprocess.run(
            [
                chromium,
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                f"--user-data-dir={tmp}/profile",
                "--enable-logging=stderr",
                "--v=0",
                "--virtual-time-budget=3000",
                "--window-size=1200,900",
                f"--screenshot={shot}",
                (site / f"{page}.html").resolve().as_uri(),
            ],
            capture_output=True,
            text=True,
            timeout=120,
        )
        for line in done.stderr.splitlines():
            if "CONSOLE" in line and ("Uncaught" in line or "Error" in line):
                problems.append(f"{page}: console: {line.strip()}")
        if not shot.is_file():
            return [*problems, f"{page}: no screenshot (chromium exit {done.returncode})"]
        pixels = np.asarray(Image.open(shot).convert("L"), dtype=float)
        if pixels.std() < 5.0:  # one colour: nothing rendered
            problems.append(f"{page}: the screenshot is blank")
    return problems


def main(argv: list[str]) -> int:
    site = Path(argv[1])
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        print("check_site: headless Chromium is required (.ci/install-browser)", file=sys.stderr)
        return 1
    problems = [f"not in the API reference: {name}" for name in missing_from_reference(site)]
    for page in TOP_PAGES:
        problems += page_problems(site, page, chromium)
    for problem in problems:
        print(f"check_site: {problem}", file=sys.stderr)
    names = len(armfuzzy.__all__)
    print(f"check_site: {len(TOP_PAGES)} pages opened, {names} public names checked")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
