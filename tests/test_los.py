"""Line-of-Sight guidance (guidance/los.py)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from configs.los import load_los
from guidance.los import LosParams, LosState, los_step

PATH = np.array([[0.0, 0.0], [100.0, 0.0], [100.0, 100.0], [0.0, 100.0]])


def test_eq24_lookahead_point_and_cross_track():
    p = LosParams(lookahead_m=20.0, acceptance_radius_m=5.0)
    pos = np.array([30.0, 10.0])  # 10 m to starboard (east) of the northbound first leg
    out, st = los_step(p, PATH, LosState(), 0.0, pos)
    assert out.xte_m == pytest.approx(10.0) and out.along_track_m == pytest.approx(30.0) and out.leg == 0
    # eq. (24): atan2 towards the point 20 m ahead of the projection on the leg
    los_point = np.array([30.0 + 20.0, 0.0])
    assert out.psi_d_rad == pytest.approx(math.atan2(los_point[1] - pos[1], los_point[0] - pos[0]))
    assert out.psi_d_rad == pytest.approx(-math.atan(10.0 / 20.0))  # steer back to port


@pytest.mark.parametrize("mode", ["circle", "along_track"])
def test_waypoint_switching(mode):
    p = LosParams(lookahead_m=20.0, acceptance_radius_m=5.0, switching=mode)
    st = LosState()
    out, st = los_step(p, PATH, st, 0.0, np.array([96.0, 1.0]))
    assert out.leg == 1  # within 5 m of the first corner
    out, st = los_step(p, PATH, st, 0.1, np.array([50.0, 1.0]))
    assert out.leg == 1  # never goes back
    assert out.xte_m == pytest.approx(50.0)  # leg 1 runs east along x = 100: 50 m to its starboard
    assert out.psi_d_rad == pytest.approx(math.pi / 2 - math.atan(50.0 / 20.0))  # cut towards the leg
    out, st = los_step(p, PATH, LosState(leg=2), 0.0, np.array([2.0, 99.0]))
    assert not out.done  # the last waypoint is met at its perpendicular plane, not within R of it
    out, st = los_step(p, PATH, st, 0.1, np.array([-0.5, 99.0]))
    assert out.done and out.leg == 2 and out.dist_to_wp_m == pytest.approx(math.hypot(0.5, 1.0))
    # a waypoint overshot without entering its circle is still left (along-track past the leg end)
    out, _ = los_step(LosParams(20.0, 2.0, "circle"), PATH, LosState(), 0.0, np.array([104.0, -9.0]))
    assert out.leg == 1


def simulate_drift(params: LosParams, current_m_s: float, seconds: float = 400.0) -> np.ndarray:
    """A kinematic vehicle at 1.6 m/s, heading = psi_d, pushed sideways by a current: returns |xte| history."""
    path = np.array([[0.0, 0.0], [5000.0, 0.0]])
    pos, st, dt, xte = np.array([0.0, -30.0]), LosState(), 0.1, []
    for i in range(int(seconds / dt)):
        out, st = los_step(params, path, st, i * dt, pos)
        pos = pos + dt * (1.6 * np.array([math.cos(out.psi_d_rad), math.sin(out.psi_d_rad)]) + [0.0, current_m_s])
        xte.append(out.xte_m)
    return np.array(xte)


def test_integral_los_removes_the_current_offset():
    plain = simulate_drift(LosParams(20.0, 5.0, integral_gain=0.0), 0.2)
    ilos = simulate_drift(LosParams(20.0, 5.0, integral_gain=0.3, integral_limit_m=20.0), 0.2)
    # plain LoS settles where the crab angle balances the drift: e = Delta tan(asin(0.2/1.6)), 2.5 m
    assert abs(plain[-1]) == pytest.approx(20.0 * math.tan(math.asin(0.2 / 1.6)), rel=0.05)
    assert abs(ilos[-1]) < 0.05
    assert np.abs(ilos[-500:]).max() < 0.1


def test_integral_state_is_bounded():
    p = LosParams(20.0, 5.0, integral_gain=0.5, integral_limit_m=5.0)
    st = LosState()
    for i in range(5000):
        _, st = los_step(p, PATH, st, i * 0.1, np.array([10.0, 200.0]))  # far off, never converging
    assert abs(p.integral_gain * st.y_int) <= 5.0 + 1e-9


def test_config_and_bad_params(tmp_path):
    params = LosParams(**load_los())
    assert params.lookahead_m > params.acceptance_radius_m
    with pytest.raises(ValueError):
        LosParams(lookahead_m=0.0, acceptance_radius_m=1.0)
    with pytest.raises(ValueError):
        los_step(params, np.array([[0.0, 0.0]]), LosState(), 0.0, np.zeros(2))
    from configs.schema import ConfigError

    bad = tmp_path / "los.toml"
    bad.write_text('lookahead_m = 20.0\nacceptance_radius_m = 8.0\nswitching = "zigzag"\nintegral_gain = 0.3\n'
                   'integral_limit_m = 15.0\n')
    with pytest.raises(ConfigError, match="switching"):
        load_los(bad)


def test_integral_state_is_projected_at_a_leg_switch():
    p = LosParams(20.0, 5.0, integral_gain=0.3, integral_limit_m=20.0)
    st = LosState(leg=0, y_int=4.0, t_s=0.0)
    _, st90 = los_step(p, PATH, st, 0.0, np.array([99.0, 1.0]))  # a 90 deg corner
    assert st90.leg == 1 and abs(st90.y_int) < 1e-9
    gentle = np.array([[0.0, 0.0], [100.0, 0.0], [200.0, 100.0 * math.tan(math.radians(20.0))]])
    _, st20 = los_step(p, gentle, st, 0.0, np.array([99.0, 0.5]))
    assert st20.leg == 1 and st20.y_int == pytest.approx(4.0 * math.cos(math.radians(20.0)), rel=1e-3)


def test_los_repeat_is_a_second_step_at_the_same_time():
    """los_repeat gives exactly what los_step returns when called again on its own output state at the same
    time and position (the mission's hand-over check steps the law once, the heading comes from the repeat)."""
    from guidance.los import los_repeat

    rng = np.random.default_rng(7)
    params = LosParams(20.0, 8.0, integral_gain=0.15, integral_limit_m=10.0)
    path = np.cumsum(rng.normal(0.0, 40.0, size=(12, 2)), axis=0)
    state = LosState()
    pos = path[0] + (3.0, -4.0)
    checked = differs = 0
    for k in range(6000):
        t = 0.02 * k
        leg = min(state.leg, len(path) - 2)
        d = path[leg + 1] - pos
        pos = pos + 0.03 * d / max(1.0, float(np.hypot(*d))) * 50.0 + rng.normal(0.0, 0.05, 2)
        out, state = los_step(params, path, state, t, pos)
        again = los_step(params, path, state, t, pos)
        assert los_repeat(params, out, state) == again
        checked += 1
        differs += again[0].psi_d_rad != out.psi_d_rad  # the repeat sees the integral the step has just moved
        if state.done:
            break
    assert state.done and state.leg == len(path) - 2 and checked > 200 and differs > 100


def _turning_vehicle(path: np.ndarray, turn_radius_m: float | None) -> tuple[float, float]:
    """A kinematic vehicle at 1.5 m/s whose heading follows psi_d at most at 3.3 deg/s (a 26 m turning circle:
    a weak rudder, sweep seed 1061 plant #31) along `path`: the farthest it gets outside (to starboard of) the
    leg after the corner, and off that leg (either side) once 20 m along it."""
    p = LosParams(lookahead_m=20.0, acceptance_radius_m=8.0)
    pos, psi, st, dt = path[0].astype(float).copy(), math.atan2(*(path[1] - path[0])[::-1]), LosState(), 0.1
    rate = math.radians(3.3)
    outside = off = 0.0
    for i in range(2000):
        out, st = los_step(p, path, st, i * dt, pos, turn_radius_m=turn_radius_m)
        err = (out.psi_d_rad - psi + math.pi) % (2.0 * math.pi) - math.pi
        psi += max(-rate * dt, min(rate * dt, err))
        pos = pos + dt * 1.5 * np.array([math.cos(psi), math.sin(psi)])
        if out.leg == 1:
            outside = max(outside, out.xte_m)
            if out.along_track_m >= 20.0:
                off = max(off, abs(out.xte_m))
        if out.done:
            break
    return outside, off


def test_a_sharp_corner_is_turned_from_its_wheel_over_point_inside_it_not_overshot():
    from guidance.los import wheel_over_m

    a = math.radians(-63.0)  # a port turn of 63 deg after 100 m due east
    corner = np.array([0.0, 100.0])
    path = np.array([[0.0, 0.0], corner, corner + 80.0 * np.array([math.cos(0.5 * math.pi + a),
                                                                  math.sin(0.5 * math.pi + a)])])
    assert wheel_over_m(path, 0, 25.0) == pytest.approx(25.0 * math.tan(math.radians(31.5)))  # 15.3 m
    assert wheel_over_m(path, 1, 25.0) == 0.0  # the last leg ends at the last waypoint
    assert wheel_over_m(path, 0, 500.0) == pytest.approx(40.0)  # at most half of either leg
    late_out, late_off = _turning_vehicle(path, None)
    early_out, early_off = _turning_vehicle(path, 25.0)
    # switched at the corner (8 m before it) the vehicle runs on past it and 7.1 m outside the next leg; from
    # the wheel-over point it turns inside the corner and crosses the leg by 0.6 m
    assert late_out > 6.0 and early_out < 1.5, (late_out, early_out)
    assert early_off < 1.5 < late_off, (early_off, late_off)  # on the leg 20 m past the corner
    # a gentle corner is switched as before: its wheel-over point lies within the acceptance radius
    gentle = np.array([[0.0, 0.0], [0.0, 100.0], [10.0, 180.0]])
    assert wheel_over_m(gentle, 0, 25.0) < 8.0
