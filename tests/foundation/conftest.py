"""Fixtures shared by the foundation tests."""

import tempfile

import pytest


@pytest.fixture
def private_tmp(tmp_path, monkeypatch):
    """The system temp folder of this test (where the drawing and writing children work), to see
    what is left in it."""
    d = tmp_path / "systmp"
    d.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(d))
    return d
