"""Map page (mission.html) benchmark: what the page costs to write and to draw.

  default     the li2022-urban mission: time to write mission.html (page data + render + atomic
              write) beside the time plan.png takes in the same run, and the file size
  city_10000  a synthetic 10,000-building city (groundplanner.planners.zones.synthetic) with the
              default mission flown in it: write time and size; with Chromium (Debian's, driven
              by Playwright) the time from navigation to the page's data-ready, one zoom step
              redrawn, and one mousemove over the map (the track search), measured in the page

    python benchmarks/map.py --json
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from _machine import machine_info  # noqa: E402

from groundplanner.formats.html import write_mission_html  # noqa: E402
from groundplanner.pipeline import plan_scenario  # noqa: E402
from groundplanner.planners import get_planner  # noqa: E402
from groundplanner.playback import check  # noqa: E402
from groundplanner.scenario import load_mission  # noqa: E402


def _median_s(fn, repeat: int) -> float:
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return statistics.median(out)


def _browser(page: Path, repeat: int) -> dict | None:
    exe = shutil.which("chromium")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        return None
    if exe is None:
        return None
    load, zoom, move = [], [], []
    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=exe)
        for _ in range(repeat):
            pg = b.new_page(viewport={"width": 1300, "height": 900})
            t0 = time.perf_counter()
            pg.goto(page.resolve().as_uri())
            pg.wait_for_selector("body[data-ready]", state="attached", timeout=60_000)
            load.append(time.perf_counter() - t0)
            zoom.append(pg.evaluate("""() => new Promise(ok => {
                const m = groundplanner.map, t0 = performance.now();
                m.once('zoomend', () => requestAnimationFrame(() => ok((performance.now() - t0) / 1000)));
                m.setZoom(m.getZoom() + 1, {animate: false}); })"""))
            move.append(pg.evaluate("""() => { const m = groundplanner.map, c = m.getSize();
                const t0 = performance.now();
                m.fire('mousemove', {containerPoint: L.point(c.x / 2, c.y / 2), latlng: m.getCenter()});
                return (performance.now() - t0) / 1000; }"""))
            pg.close()
        b.close()
    return {"load_to_ready_s": statistics.median(load), "zoom_redraw_s": statistics.median(zoom),
            "track_hover_s": statistics.median(move), "repeat": repeat}


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    tmp = Path(tempfile.mkdtemp(prefix="gp-bench-map-"))
    res: dict = {"machine": machine_info()}

    sc = load_mission("li2022-urban")
    r = plan_scenario(sc)
    page = tmp / "mission.html"
    res["default"] = {
        "mission_html_s": _median_s(lambda: write_mission_html(page, r.mission, scenario=sc, check=r.check,
                                                               route=r.route, report=r.report), args.repeat),
        "plan_png_s": _median_s(lambda: get_planner(r.planner).plot(sc, r.route, tmp / "plan.png"), args.repeat),
        "mission_html_bytes": page.stat().st_size,
        "buildings": len(sc.buildings), "track_samples": len(r.check.playback.t_s),
    }

    from groundplanner.planners.zones.synthetic import synthetic_city
    from groundplanner.scenario.model import Building

    polys, hts, area = synthetic_city(10_000)
    city = dataclasses.replace(sc, name="city-10000", flight_area=area, buildings=tuple(
        Building(id=f"way/{k}", footprint=p, height_m=float(h), index=k) for k, (p, h) in enumerate(zip(polys, hts))))
    chk = check(r.mission, city)
    cpage = tmp / "city.html"
    res["city_10000"] = {
        "mission_html_s": _median_s(lambda: write_mission_html(cpage, r.mission, scenario=city, check=chk),
                                    max(1, args.repeat // 2)),
        "mission_html_bytes": cpage.stat().st_size, "buildings": len(city.buildings),
        "browser": _browser(cpage, max(1, args.repeat // 2)),
    }
    res["default"]["browser"] = _browser(page, max(1, args.repeat // 2))
    shutil.rmtree(tmp, ignore_errors=True)
    if args.json:
        print(json.dumps(res, indent=1))
    return res


if __name__ == "__main__":
    main()
