"""Shared fixtures."""
from __future__ import annotations

import pytest

from configs.vehicle import VehicleConfig, load_vehicle


@pytest.fixture(scope="session")
def vehicle() -> VehicleConfig:
    return load_vehicle()
