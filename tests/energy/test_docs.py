"""docs/energy.md names every parameter, preset and equation the models implement."""

from pathlib import Path

import pytest

from groundplanner.energy import MODEL_NAMES, Li2022EVTOL, Wu2025Multirotor
from groundplanner.energy._common import param_fields
from groundplanner.energy.presets import _COEFFS, _FIT_KEYS

DOC = Path(__file__).resolve().parents[2] / "docs" / "energy.md"


@pytest.fixture(scope="module")
def text():
    return DOC.read_text(encoding="utf-8")


def test_every_parameter_documented(text):
    names = [f.name for cls in (Li2022EVTOL, Wu2025Multirotor) for f in param_fields(cls)]
    names += list(_COEFFS) + list(_FIT_KEYS) + list(MODEL_NAMES)
    missing = [n for n in names if f"`{n}`" not in text and n not in text]
    assert not missing, f"not in docs/energy.md: {missing}"


@pytest.mark.parametrize("ref", ["(eq. 1", "(eq. 2", "(eq. 3)", "(eq. 4)", "(eq. 5)", "(eq. 6", "(eq. 7",
                                 "(eq. 8)", "(eq. 10)", "(eq. 11)", "(eq. 17)", "(eq. 20, corrected)",
                                 "(eq. 21, corrected)", "(eq. 24, corrected)", "(eq. 33)"])
def test_equations_numbered(text, ref):
    assert ref in text


@pytest.mark.parametrize("finding", ["S = A", "0.512", "1069.23", "250 618.10", "v0⁴", "2v0²", "ρ **s** A",
                                     "1 + κ", "0.8414", "12.45", "239.45", "transition"])
def test_findings_listed(text, finding):
    assert finding in text
