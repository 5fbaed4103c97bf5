"""Regenerate the pictures of docs/pictures.md (needs Chromium and Playwright for the page shots).

    python docs/pictures/make.py            # writes docs/pictures/*.png, about a minute

Each picture is what a command writes, downscaled and reduced to a palette to stay small.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from PIL import Image

HERE = Path(__file__).resolve().parent
WIDTH = 1000


def small(src: Path, name: str, width: int = WIDTH) -> None:
    im = Image.open(src).convert("RGB")
    if im.width > width:
        im = im.resize((width, round(im.height * width / im.width)), Image.LANCZOS)
    im.quantize(colors=96, method=Image.Quantize.MEDIANCUT).save(HERE / name, optimize=True)
    print(f"{name}: {(HERE / name).stat().st_size // 1024} KB")


def gp(*args: str) -> None:
    subprocess.run([sys.executable, "-m", "groundplanner", "-q", *args], check=False)


def page_shot(page: Path, png: Path, height: int = 1250) -> None:
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=shutil.which("chromium"))
        pg = b.new_page(viewport={"width": 1300, "height": height})
        pg.route("**/*", lambda r: r.continue_() if r.request.url.startswith("file:") else r.abort())
        pg.goto(page.resolve().as_uri())
        pg.wait_for_selector("body[data-ready]", state="attached")
        # show the linked hover: a third of the way along the track
        pg.evaluate("groundplanner.highlight(Math.floor(groundplanner.trackLatLngs.length / 3))")
        pg.screenshot(path=str(png))
        b.close()


def main() -> None:
    tmp = Path(tempfile.mkdtemp(prefix="gp-pictures-"))
    gp("plan", "--out", str(tmp / "zones"))
    page_shot(tmp / "zones" / "mission.html", tmp / "page.png")
    small(tmp / "page.png", "mission-page.png")
    small(tmp / "zones" / "plan.png", "plan-zones.png")
    gp("simulate", str(tmp / "zones" / "report.json"), "-o", str(tmp / "pb.csv"), "--plot", str(tmp / "playback.png"))
    small(tmp / "playback.png", "playback.png")
    gp("energy", "--vehicle", "wu2025-multirotor", "--payload-kg", "1", "--wind", "5,0", "-o", str(tmp / "curves.png"))
    small(tmp / "curves.png", "energy-curves.png")
    # the corridor mission with its return leg (an order with return_to_launch = true)
    order = Path(__file__).resolve().parents[2] / "missions" / "wu2025-corridor" / "order.toml"
    text = order.read_text(encoding="utf-8")
    text = text.replace("return_to_launch = false", "return_to_launch = true")
    if "return_to_launch" not in text:
        text = "return_to_launch = true\n" + text
    (tmp / "corridor.toml").write_text(text.replace('buildings = "', f'buildings = "{order.parent}/'))
    gp("plan", "--order", str(tmp / "corridor.toml"), "--planner", "corridor", "--out", str(tmp / "corridor"))
    small(tmp / "corridor" / "plan.png", "plan-corridor.png")
    page_shot(tmp / "corridor" / "mission.html", tmp / "page-corridor.png", height=1000)
    small(tmp / "page-corridor.png", "mission-page-corridor.png")
    shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
