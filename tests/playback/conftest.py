import pytest

from .helpers import scenario


@pytest.fixture
def sc():
    return scenario()
