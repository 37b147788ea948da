"""Shared fixtures and the hypothesis profile (deterministic in CI)."""

import pytest
from hypothesis import HealthCheck, settings

from scatter.scenarios import WORLD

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
