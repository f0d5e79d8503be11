"""Shared test helpers: golden-file regeneration flag and the POV-Ray marker."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from povballoon.render.povray import povray_path

TESTS = Path(__file__).resolve().parent
FIXTURES = TESTS / "fixtures"
GOLDEN = TESTS / "golden"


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
