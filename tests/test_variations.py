"""harness.variations.vary_scenario and its ranges file configs/scenarios/sweep.toml (configs.sweep)."""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from configs.scenario import load_scenario
from configs.schema import ConfigError
from configs.sweep import DEFAULT_SWEEP, load_sweep
from geometry.frames import ned_to_dock
from harness.variations import vary_scenario


@pytest.fixture(scope="module")
def base():
    return load_scenario()


@pytest.fixture(scope="module")
def ranges():
    return load_sweep()


def _wrap_deg(a: float) -> float:
    return (math.degrees(a) + 180.0) % 360.0 - 180.0


def test_same_seed_and_index_same_scenario(base, ranges):
    a, b = vary_scenario(base, 7, 3, ranges), vary_scenario(base, 7, 3)
    assert a == b
    assert a.run.seed == b.run.seed and a.vehicle.north_m == b.vehicle.north_m


def test_different_indices_and_seeds_differ(base, ranges):
    runs = [vary_scenario(base, 1, i, ranges) for i in range(10)]
    assert len({s.run.seed for s in runs}) == 10
    assert len({(round(s.vehicle.north_m, 6), round(s.vehicle.east_m, 6)) for s in runs}) == 10
    assert len({round(s.current.speed_m_s, 9) for s in runs}) == 10
    assert vary_scenario(base, 2, 0, ranges).run.seed != runs[0].run.seed


def test_ranges_respected_and_centred(base, ranges):
    v0, c0, d0, l0 = base.vehicle, base.current, base.dock, base.lbl
    starts, speeds, dirs = [], [], []
    for i in range(40):
        s = vary_scenario(base, 1, i, ranges)
        v, c, d, lbl = s.vehicle, s.current, s.dock, s.lbl
        dist = math.hypot(v.north_m - v0.north_m, v.east_m - v0.east_m)
        assert dist <= 40.0 + 1e-9
        assert abs(_wrap_deg(v.heading_rad - v0.heading_rad)) <= 30.0 + 1e-9
        assert v.depth_m == v0.depth_m and v.speed_m_s == v0.speed_m_s
        assert 0.1 <= c.speed_m_s <= 0.3
        assert abs(_wrap_deg(c.direction_rad - c0.direction_rad)) <= 45.0 + 1e-9
        assert 0.3 <= lbl.range_sigma_m <= 0.8 and 0.02 <= lbl.outlier_rate <= 0.08
        assert 0.05 <= lbl.dropout_rate <= 0.15
        assert 0.5 * d0.drift_m <= d.drift_m <= 1.5 * d0.drift_m
        assert 0.5 * d0.yaw_rad <= d.yaw_rad <= 1.5 * d0.yaw_rad
        assert 0.5 * d0.wander_time_s <= d.wander_time_s <= 1.5 * d0.wander_time_s
        # the base dock weathervanes (no axis_heading_deg in dock.toml): its axis points into the drawn current
        assert abs(_wrap_deg(d.axis_heading_rad - (c.direction_rad + math.pi))) < 1e-9
        # the LBL transponders on the dock's nodes are where the turned layout puts them
        nodes = d.node_positions_ned()
        for b in lbl.beacons:
            assert b.on_dock and np.allclose(b.position_ned, nodes[b.id])
        assert (d.north_m, d.east_m, d.depth_m) == (d0.north_m, d0.east_m, d0.depth_m)
        assert s.obstacles == base.obstacles and s.judge == base.judge and s.sensors == base.sensors
        starts.append(dist)
        speeds.append(c.speed_m_s)
        dirs.append(_wrap_deg(c.direction_rad - c0.direction_rad))
    # wide enough to matter: the draws spread over the ranges, around the base values
    assert max(starts) > 25.0 and max(speeds) > 0.25 and min(speeds) < 0.15
    assert max(dirs) > 25.0 and min(dirs) < -25.0
    assert abs(np.mean(speeds) - c0.speed_m_s) < 0.04
    assert l0.range_sigma_m == 0.5  # the base is untouched


def test_varied_scenarios_are_valid(base, ranges):
    for i in range(40):
        s = vary_scenario(base, 3, i, ranges)
        p = (s.vehicle.north_m, s.vehicle.east_m)
        assert min(ob.distance(p) for ob in s.obstacles) >= ranges.start_min_clearance_m
        d = ned_to_dock([*p, s.vehicle.depth_m], s.dock.mean_position_ned, s.dock.axis_heading_rad)
        assert math.hypot(d[0], d[1]) > 100.0
        ahead = s.dock.mean_position_ned + ranges.approach_length_m * -np.array(
            [math.cos(s.dock.axis_heading_rad), math.sin(s.dock.axis_heading_rad), 0.0])
        assert min(ob.segment_distance(ahead, s.dock.mean_position_ned) for ob in s.obstacles) >= \
            ranges.approach_clearance_m


def test_pinned_dock_axis_stays(base, ranges):
    pinned = replace(base, dock=replace(base.dock, axis_heading_rad=base.dock.axis_heading_rad - 0.1))
    for i in range(5):
        assert vary_scenario(pinned, 1, i, ranges).dock.axis_heading_rad == pinned.dock.axis_heading_rad
    fixed = replace(ranges, dock_weathervanes=False)
    assert vary_scenario(base, 1, 0, fixed).dock.axis_heading_rad == base.dock.axis_heading_rad


def test_each_quantity_has_its_own_stream(base, ranges):
    wider = replace(ranges, lbl_range_sigma_m=(0.1, 2.0), current_speed_m_s=(0.0, 0.5))
    a, b = vary_scenario(base, 1, 4, ranges), vary_scenario(base, 1, 4, wider)
    assert a.vehicle == b.vehicle and a.run.seed == b.run.seed and a.dock.drift_m == b.dock.drift_m
    assert a.lbl.range_sigma_m != b.lbl.range_sigma_m


def test_bad_seed_or_index_and_impossible_start(base, ranges):
    with pytest.raises(ValueError, match="index"):
        vary_scenario(base, 1, -1, ranges)
    with pytest.raises(ValueError, match="sweep_seed"):
        vary_scenario(base, 1.5, 0, ranges)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="no start"):
        vary_scenario(base, 1, 0, replace(ranges, start_min_clearance_m=500.0, max_draws=20))


def _write(tmp_path, text: str):
    p = tmp_path / "sweep.toml"
    p.write_text(text)
    return p


def test_loader_reads_the_shipped_file():
    r = load_sweep()
    assert r.path == str(DEFAULT_SWEEP)
    assert r.current_speed_m_s == (0.1, 0.3) and math.isclose(math.degrees(r.start_heading_rad), 30.0)
    assert r.dock_weathervanes is True and r.max_draws == 1000


@pytest.mark.parametrize("old, new, key", [
    ("radius_m = 40.0", "radius_m = -1.0", "start.radius_m"),
    ("speed_m_s = [0.1, 0.3]", "speed_m_s = [0.3, 0.1]", "current.speed_m_s"),
    ("range_sigma_m = [0.3, 0.8]", "range_sigma_m = [0.3]", "lbl.range_sigma_m"),
    ("dock_weathervanes = true", "dock_weathervanes = 1", "current.dock_weathervanes"),
    ("outlier_rate = [0.02, 0.08]", "outlier_rate = [0.02, 0.08]\noutlier_rat = 0.1", "lbl.outlier_rat"),
    ("max_draws = 1000", "", "validity.max_draws"),
])
def test_loader_errors_name_file_and_key(tmp_path, old, new, key):
    text = DEFAULT_SWEEP.read_text()
    assert old in text
    p = _write(tmp_path, text.replace(old, new))
    with pytest.raises(ConfigError) as err:
        load_sweep(p)
    assert err.value.key == key and err.value.path == str(p)


def test_loader_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="file not found"):
        load_sweep(tmp_path / "nope.toml")


def test_an_effective_scenario_goes_to_the_simulator_as_json_exactly(tmp_path):
    """The launcher computes the variation (the harness's) and writes RUN/scenario.json; auv-sitl reads it back
    equal to the last bit (dataclass equality), for the default scenario and varied ones of every family."""
    from configs.scenario import DEFAULT_SCENARIO, load_scenario
    from configs.scenario_json import load_scenario_json, write_scenario_json
    from configs.schema import ConfigError
    from harness.families import load_families
    from harness.inproc import sweep_scenario

    fams = load_families()
    cases = [load_scenario(DEFAULT_SCENARIO)] + [sweep_scenario(3, 5, *fams[f]) for f in fams]
    for k, sc in enumerate(cases):
        p = write_scenario_json(sc, tmp_path / f"s{k}.json")
        assert load_scenario_json(p) == sc
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "auv-scenario/1", "scenario": {"__class__": "Nope"}}')
    with pytest.raises(ConfigError, match="unknown scenario class"):
        load_scenario_json(bad)
    bad.write_text("{not json")
    with pytest.raises(ConfigError, match="cannot read"):
        load_scenario_json(bad)
