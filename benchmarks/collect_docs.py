"""Rebuild docs/benchmarks.md from the per-area pages in docs/bench/ (each written from its own
benchmark run by `python benchmarks/<name>.py`). Run after updating any of them:

    python benchmarks/collect_docs.py
"""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
AREAS = [("zones", "Zones planner (issue 4)"), ("corridor", "Corridor planner (issue 5)"),
         ("link", "MAVLink link (issue 7)"), ("batch", "Fleet batch (issue 9)"),
         ("map", "Map page (issue 18)"),
         ("calibration", "Calibration on real flights (issue 15)"),
         ("energy_logs", "Energy on real flights: replay and margin (issue 15)"),
         ("end_to_end", "End to end (issue 16)")]

HEADER = """# Benchmarks

Every figure comes from `python benchmarks/<name>.py --json` (one JSON object per run, each
comparison measured side by side in the same run); medians and ratios, because the machine is
shared and noisy. Machines: 2 vCPU, 24 GiB, Python 3.11.7, shared with other sessions; the
processor and the load average of each run are stated on its own page (earlier pages ran on an AMD
EPYC, the pages of December 2026 on an Intel Xeon, mostly at load average 10-15: read their ratios,
not their absolute times). No test asserts a time.

This page is assembled from `docs/bench/*.md` by `python benchmarks/collect_docs.py`.
"""


def section(name: str, title: str) -> str:
    text = (ROOT / "docs" / "bench" / f"{name}.md").read_text(encoding="utf-8").strip()
    lines = text.splitlines()
    if lines and lines[0].startswith("#"):
        lines = lines[1:]
    body = "\n".join(re.sub(r"^(#+) ", lambda m: "#" * min(len(m.group(1)) + 1, 6) + " ", ln)
                     if ln.startswith("#") else ln for ln in lines).strip()
    return f"## {title}\n\n{body}\n"


def main() -> None:
    parts = [HEADER] + [section(n, t) for n, t in AREAS]
    out = ROOT / "docs" / "benchmarks.md"
    out.write_text("\n".join(parts), encoding="utf-8")
    print(out)


if __name__ == "__main__":
    main()
