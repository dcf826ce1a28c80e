"""The guidance issue's must-show figures, computed by the benchmark's own functions on its own scenes
(configs/benchmarks/guidance.toml): homing, the vector field and the closed-loop LoS flights (Fig. 8).
No timing assertions (plan and replan times are printed by python -m benchmarks.guidance)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from benchmarks.guidance import homing_section, load_scene, los_section, vector_field_section
from configs.control import load_control
from configs.docking import load_docking
from configs.homing import load_homing
from configs.los import load_los
from guidance.los import LosParams


@pytest.fixture(scope="module")
def scene():
    return load_scene()


def test_homing_cases_reach_the_goal_with_clearance(scene):
    hom, data = homing_section(scene, load_homing())
    assert hom["cases"] == 10 and hom["reached"] == hom["cases"]
    assert all(c["goal_err_m"] <= data["cfg"].resolution_m for c in hom["per_case"])  # within one cell
    assert hom["min_clearance_m"] >= hom["safety_radius_m"]
    assert hom["no_path_detected"] and "reach" in hom["no_path_reason"].lower()


def test_vector_field_minima_and_docking_orientation(scene, vehicle):
    speed = vehicle.prop_advance_k_m * scene.rpm * 2 * math.pi / 60
    vf, data = vector_field_section(scene, load_docking(), speed)
    assert vf["equal_weights_minimum_err_m"] <= 0.5
    assert vf["second_set_minimum_to_dock_m"] <= 0.5
    assert vf["final_heading_err_deg"] <= 5.0 and all(vf["reached"])
    first_min = np.array(vf["first_set_minimum_m"])
    assert np.min(np.hypot(*(scene.nodes3 - first_min).T)) > 20.0  # the first set leaves it in the valley
    assert all(p.switch_index is not None for p in data["paths"])


@pytest.mark.slow
def test_closed_loop_los_flight_docks_in_the_cross_current(scene, vehicle):
    out, flights = los_section(scene, load_docking(), vehicle, load_control(), LosParams(**load_los()))
    sw = out["switching"]
    assert sw["reached"]
    assert sw["xte_rms_m"] <= 2.0
    assert sw["final_dist_to_dock_m"] <= vehicle.length_m
    assert sw["final_heading_err_deg"] <= 10.0
    # the current is across the final approach: the vehicle crabs into it rather than drifting off the path
    _, _, f = flights["switching"]
    assert np.abs(f.xte[-500:]).max() < 3.0
    assert out["constant"]["reached"]
