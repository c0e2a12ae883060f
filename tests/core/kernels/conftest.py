"""Kernel tests: each runs with the kernels requested (``auto``), whatever the caller's
environment says, unless it sets the variable itself."""

import pytest

from core.kernels import loader


@pytest.fixture(autouse=True)
def kernels_auto(monkeypatch):
    monkeypatch.setenv(loader.MODE_VARIABLE, "auto")
    yield
