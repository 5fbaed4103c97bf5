"""How many examples the fuzz tests draw: a few in the suite, many on demand.

    GROUNDPLANNER_FUZZ_EXAMPLES=3000 pytest --hypothesis-profile=explore \
        tests/link/test_hardening.py tests/formats/test_input_gate.py
"""

from __future__ import annotations

import os


def fuzz_examples(default: int) -> int:
    return int(os.environ.get("GROUNDPLANNER_FUZZ_EXAMPLES", default))
