"""Shared test helpers: golden-file regeneration flag and the POV-Ray marker."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from povballoon.render.povray import povray_path

TESTS = Path(__file__).resolve().parent
FIXTURES = TESTS / "fixtures"
GOLDEN = TESTS / "golden"


@pytest.fixture(autouse=True, scope="session")
def _own_user_cache(tmp_path_factory):
    """Every test run stores solved states in a cache of its own (XDG_CACHE_HOME, which the
    CLI processes the tests start inherit), never in the user's."""
    previous = os.environ.get("XDG_CACHE_HOME")
    os.environ["XDG_CACHE_HOME"] = str(tmp_path_factory.mktemp("xdg-cache"))
    yield
    if previous is None:
        os.environ.pop("XDG_CACHE_HOME", None)
    else:
        os.environ["XDG_CACHE_HOME"] = previous


@pytest.fixture
def solves(monkeypatch) -> list[int]:
    """The frames every membrane's unpressed chain solves from now on, in order (one entry
    per step: ``BalloonPhysics.advance``)."""
    import povballoon.physics.balloon as balloon_module

    solved: list[int] = []
    real = balloon_module.BalloonPhysics.advance

    def counting(self, state, ratio, frame, solver=None):
        solved.append(frame)
        return real(self, state, ratio, frame, solver)
    monkeypatch.setattr(balloon_module.BalloonPhysics, "advance", counting)
    return solved


def pytest_addoption(parser):
    parser.addoption("--update-golden", action="store_true", default=False,
                     help="rewrite tests/golden/* from the current output (review the diff!)")


@pytest.fixture
def update_golden(request) -> bool:
    return request.config.getoption("--update-golden")


def pytest_collection_modifyitems(config, items):
    if povray_path() is None:
        if os.environ.get("CI"):
            raise pytest.UsageError("CI=true but POV-Ray is not installed: the render tests must run in CI")
        skip = pytest.mark.skip(reason="POV-Ray is not installed (no 'povray' on PATH); `make test` installs it")
        for item in items:
            if "povray" in item.keywords:
                item.add_marker(skip)
