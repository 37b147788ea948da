"""Shared fixtures and the hypothesis profile (deterministic in CI)."""

import os
import shutil

import pytest
from hypothesis import HealthCheck, settings

from control.scenarios import WORLD

settings.register_profile(
    "wavecontrol",
    derandomize=True,
    deadline=None,
    max_examples=20,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
settings.load_profile("wavecontrol")


@pytest.fixture
def water():
    return WORLD.medium


@pytest.fixture
def frequency():
    return WORLD.frequency


def _chromium() -> str | None:
    return os.environ.get("CHROMIUM") or shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.fixture(scope="session")
def browser():
    """Headless Chromium (Debian's ``chromium``, ``make browser``) driven by playwright. Where it is
    missing the tests that use it are skipped, unless ``WAVECONTROL_REQUIRE_BROWSER`` is set
    (``.ci/run`` sets it), when they fail."""
    path = _chromium()
    if path is None:
        if os.environ.get("WAVECONTROL_REQUIRE_BROWSER"):
            pytest.fail("no Chromium found (set CHROMIUM or run `make browser`); WAVECONTROL_REQUIRE_BROWSER is set")
        pytest.skip("no Chromium on this machine: `make browser` installs Debian's")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=path, args=["--no-sandbox"])
        yield b
        b.close()
