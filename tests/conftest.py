"""Shared fixtures."""
from __future__ import annotations

import os
import tempfile

import pytest

# daemons started by the tests keep their parameter and mission stores here, never in the user's state folder
os.environ["AUV_STATE_DIR"] = tempfile.mkdtemp(prefix="auv-test-state-")

from configs.vehicle import VehicleConfig, load_vehicle


@pytest.fixture(scope="session")
def vehicle() -> VehicleConfig:
    return load_vehicle()
