"""The pure parts of pilot and companion control: MANUAL_CONTROL sticks to fins and propeller (autopilot.pilot),
the GUIDED go-to law (guidance.goto), GUIDED targets from their messages (autopilot.gcs.guided), the
standard-modes tables (autopilot.gcs.standard_modes) and the vehicle's identity (autopilot.gcs.identity)."""
from __future__ import annotations

import itertools
import math
from types import SimpleNamespace

import numpy as np
import pytest

from autopilot.gcs import standard_modes
from autopilot.gcs.guided import TargetError, position_target, reposition_target
from autopilot.gcs.identity import Identity
from autopilot.gcs.mission_items import MissionLimits, ned_to_geodetic
from autopilot.pilot import INVALID, PilotInput, PilotMap, pilot_command
from configs.modes import MODE_NUMBERS_BY_NAME, MODES
from guidance.goto import (
    GotoSettings,
    StationSettings,
    approach_aim,
    clear_approach,
    clear_turn,
    goto,
    rpm_for_speed,
    speed_profile,
    station_keep,
    upstream_aim,
    upstream_off_rad,
)

LIMITS = MissionLimits(36.8, -121.9, 50.0, 20000.0)


# -- MANUAL_CONTROL ---------------------------------------------------------------------------------------------
def test_the_rudder_sign_turns_the_vehicle_the_way_the_stick_points(vehicle):
    m = PilotMap.from_vehicle(vehicle)
    rudder, stern, _bp, _bs, rpm = pilot_command(PilotInput(0, 0, 500, 1000), m)
    # a yaw-right stick must give a positive (starboard) yaw moment N = Ndr * rudder * u^2 (scaled)
    assert vehicle.hydro["Ndr"].value * rudder > 0.0
    assert rudder == pytest.approx(-vehicle.fin_max_rad)  # the NPS AUV's Ndr < 0: full negative rudder
    assert stern == 0.0 and rpm == 0.0
    _r, stern_up, _bp, _bs, _rpm = pilot_command(PilotInput(0, 0, 1000, 0), m)
    assert vehicle.hydro["Mds"].value * stern_up > 0.0  # throttle up: nose-up pitch moment (climb)


def test_sticks_scale_and_clamp_and_an_invalid_axis_is_centred(vehicle):
    m = PilotMap.from_vehicle(vehicle)
    assert pilot_command(PilotInput(1000, 0, 500, 0), m)[4] == pytest.approx(vehicle.prop_max_rpm)
    assert pilot_command(PilotInput(-500, 0, 500, 0), m)[4] == pytest.approx(-0.5 * vehicle.prop_max_rpm)
    assert pilot_command(PilotInput(30000, 0, 500, 0), m)[4] == pytest.approx(vehicle.prop_max_rpm)
    assert pilot_command(PilotInput(0, 0, 500, -250), m)[0] == pytest.approx(0.25 * vehicle.fin_max_rad)
    assert pilot_command(PilotInput(INVALID, INVALID, INVALID, INVALID), m) == (0.0, 0.0, 0.0, 0.0, 0.0)
    assert pilot_command(PilotInput(0, 0, 0, 0), m)[1] == pytest.approx(-pilot_command(PilotInput(0, 0, 1000, 0),
                                                                                       m)[1])


# -- the go-to law ------------------------------------------------------------------------------------------
S = GotoSettings(gain_1_s=0.1, decel_m_s2=0.01, max_speed_m_s=1.5, min_speed_m_s=0.15, extend_m=40.0,
                 extend_rad=math.radians(100.0))


def test_speed_profile_is_braking_limited_and_capped():
    assert speed_profile(0.0, S) == 0.0
    assert speed_profile(1.0, S) == pytest.approx(0.1)  # k s near the point
    assert speed_profile(20.0, S) == pytest.approx(math.sqrt(2 * 0.01 * 20.0))  # sqrt(2 a s)
    assert speed_profile(500.0, S) == 1.5
    v = [speed_profile(x, S) for x in np.linspace(0.0, 200.0, 401)]
    assert all(b >= a for a, b in itertools.pairwise(v))  # slower the closer


def test_goto_heads_for_the_point_and_crabs_against_the_current():
    c = goto(np.zeros(2), np.array([200.0, 0.0]), 0.0, None, 0.0, S)
    assert c.psi_d_rad == pytest.approx(0.0) and c.speed_m_s == pytest.approx(1.5) and c.distance_m == 200.0
    # a 0.3 m/s current towards the east: the vehicle points west of north to make good a course north
    c = goto(np.zeros(2), np.array([200.0, 0.0]), 0.0, np.array([0.0, 0.3]), 0.0, S)
    assert c.psi_d_rad == pytest.approx(math.atan2(-0.3, 1.5))


def test_goto_does_not_chase_a_point_inside_its_turning_circle_and_stops_at_it():
    # 15 m away, dead abeam: turning at it would orbit it; the heading is kept to open the distance
    c = goto(np.zeros(2), np.array([0.0, -15.0]), math.radians(100.0), None, 1.234, S)
    assert c.psi_d_rad == 1.234 and c.speed_m_s > 0.5
    # there: no demand, the heading kept
    c = goto(np.zeros(2), np.array([0.5, 0.0]), 0.0, None, 0.7, S)
    assert c.speed_m_s == 0.0 and c.psi_d_rad == 0.7


def test_rpm_for_speed_inverts_the_surge_model(vehicle):
    m11 = vehicle.mass_matrix()[0, 0]
    r2cd0 = vehicle.r(2) * vehicle.prop_cd0
    surge = (m11, r2cd0, vehicle.prop_advance_k_m)
    # steady at the demand: the straight-run map u = k n
    rpm = rpm_for_speed(1.0, 1.0, surge, 10.0, -1500.0, 1500.0)
    assert rpm == pytest.approx(1.0 / vehicle.prop_advance_k_m * 60.0 / (2.0 * math.pi))
    # the acceleration it asks for is (u_d - u) / tau through the same equation
    rpm = rpm_for_speed(0.8, 1.0, surge, 20.0, -1500.0, 1500.0)
    kn = vehicle.prop_advance_k_m * rpm * 2.0 * math.pi / 60.0
    assert r2cd0 * (abs(kn) * kn - 1.0) / m11 == pytest.approx((0.8 - 1.0) / 20.0)
    assert rpm_for_speed(0.0, 1.4, surge, 1.0, -900.0, 1500.0) == -900.0  # hard braking, clamped
    assert rpm_for_speed(0.0, 0.0, surge, 10.0, -900.0, 900.0) == 0.0


STN = StationSettings(gain_1_s=0.1, max_ground_m_s=0.15, max_off_rad=math.radians(60.0), min_speed_m_s=0.15,
                      max_speed_m_s=1.5)


def test_station_keep_heads_into_the_current_at_its_speed_over_the_point():
    current = np.array([0.0, -0.2])  # setting west: into it is east
    c = station_keep(np.zeros(2), np.zeros(2), current, STN)
    assert c.psi_d_rad == pytest.approx(math.pi / 2) and c.speed_m_s == pytest.approx(0.2) and c.distance_m == 0.0
    assert upstream_off_rad(math.pi / 2, current) == pytest.approx(0.0)
    assert upstream_off_rad(-math.pi / 2, current) == pytest.approx(math.pi)
    # 40 m down-current of the point: the demand over ground is capped, the heading stays into the current
    c = station_keep(np.array([0.0, -40.0]), np.zeros(2), current, STN)
    assert c.psi_d_rad == pytest.approx(math.pi / 2) and c.speed_m_s == pytest.approx(0.2 + 0.15)
    # abeam of it: the heading turns towards the point, at most 60 deg off into the current
    c = station_keep(np.array([-40.0, 0.0]), np.zeros(2), current, STN)
    assert c.psi_d_rad == pytest.approx(math.atan2(0.2, 0.15))
    c = station_keep(np.array([-40.0, 0.0]), np.zeros(2), np.array([0.0, -0.02]), STN)
    assert c.psi_d_rad == pytest.approx(math.radians(30.0))  # clamped at 60 deg off east
    # up-current of it: slower than the current, below steerage way if need be, so the current carries it back
    # (held at steerage way, 0.15 m/s, a 0.12 m/s current could never bring it back)
    c = station_keep(np.array([0.0, 40.0]), np.zeros(2), current, STN)
    assert c.psi_d_rad == pytest.approx(math.pi / 2) and c.speed_m_s == pytest.approx(0.2 - 0.15)
    weak = np.array([0.0, -0.12])
    c = station_keep(np.array([0.0, 0.5]), np.zeros(2), weak, STN)
    assert c.speed_m_s == pytest.approx(0.12 - 0.05)
    assert c.speed_m_s * math.sin(c.psi_d_rad) + weak[1] < 0.0  # over ground: back down-current to the point
    # down-current of it, the point ahead: at least steerage way (0.12 + 0.01 asked)
    c = station_keep(np.array([0.0, -0.1]), np.zeros(2), weak, STN)
    assert c.speed_m_s == pytest.approx(0.15)


def test_station_keep_comes_to_rest_over_the_point_with_the_current_known():
    """A point mass whose velocity through the water follows the demand with a 10 s lag, in a 0.2 m/s current:
    from 3.6 m off it settles over the point without leaving 5 m; told a current 0.05 m/s off, it stands off
    by about that error over the gain (0.5 m)."""

    def fly(current_told: np.ndarray) -> tuple[np.ndarray, float]:
        true_c = np.array([0.0, -0.2])
        pos, v_w, dt, worst = np.array([3.0, -2.0]), np.array([0.0, 0.2]), 0.1, 0.0
        for _ in range(6000):  # 600 s
            c = station_keep(pos, np.zeros(2), current_told, STN)
            want = c.speed_m_s * np.array([math.cos(c.psi_d_rad), math.sin(c.psi_d_rad)])
            v_w = v_w + (want - v_w) * dt / 10.0
            pos = pos + (v_w + true_c) * dt
            worst = max(worst, float(np.hypot(*pos)))
        return pos, worst

    pos, worst = fly(np.array([0.0, -0.2]))
    assert np.hypot(*pos) < 0.05 and worst < 5.0
    pos, worst = fly(np.array([0.05, -0.2]))
    assert np.hypot(*pos) == pytest.approx(0.5, abs=0.05) and worst < 5.0



def test_upstream_aim_runs_the_end_of_the_transit_up_the_current_onto_the_point():
    current = np.array([0.0, -0.2])  # setting west: up-current is east
    target = np.array([10.0, 20.0])
    # 100 m down-current and 30 m to the side: a carrot on the line 20 m up-current of the vehicle
    aim = upstream_aim(np.array([40.0, -80.0]), target, current, 20.0)
    assert aim == pytest.approx([10.0, -60.0])
    # within the last 20 m of the line, and up-current of the point: the point itself
    assert upstream_aim(np.array([12.0, 5.0]), target, current, 20.0) == pytest.approx(target)
    assert upstream_aim(np.array([-30.0, 60.0]), target, current, 20.0) == pytest.approx(target)
    assert upstream_aim(np.array([40.0, -80.0]), target, np.zeros(2), 20.0) == pytest.approx(target)

def test_approach_aim_stages_down_current_then_runs_up_the_line():
    current = np.array([0.0, -0.2])  # setting west: up-current is east, the line runs along y through the point
    target = np.array([10.0, 20.0])
    stage, cone = 40.0, math.radians(45.0)
    stage_point = [10.0, -20.0]
    # up-current of the point, or beside it: the staging point 40 m down-current, not the point
    for pos in ([10.0, 60.0], [40.0, 20.0], [-15.0, 5.0]):
        aim, on = approach_aim(np.array(pos), target, current, 20.0, stage, cone, False)
        assert not on and aim == pytest.approx(stage_point), pos
    # 30 m down-current and 25 m to the side: inside the cone, on the line (the carrot of upstream_aim)
    aim, on = approach_aim(np.array([35.0, -10.0]), target, current, 20.0, stage, cone, False)
    assert on and aim == pytest.approx([10.0, 10.0])
    # down-current but outside the cone, or less than stage / 2 down: staging still
    assert not approach_aim(np.array([45.0, -10.0]), target, current, 20.0, stage, cone, False)[1]
    assert not approach_aim(np.array([10.0, 5.0]), target, current, 20.0, stage, cone, False)[1]
    # on the line it stays on (the same point, latched), to 5 m past the point up-current ...
    aim, on = approach_aim(np.array([10.0, 5.0]), target, current, 20.0, stage, cone, True)
    assert on and aim == pytest.approx(target)
    assert approach_aim(np.array([13.0, 24.0]), target, current, 20.0, stage, cone, True)[1]
    # ... and past that, back to the staging point, to come round
    aim, on = approach_aim(np.array([13.0, 26.0]), target, current, 20.0, stage, cone, True)
    assert not on and aim == pytest.approx(stage_point)
    # no current: the point itself
    aim, on = approach_aim(np.array([40.0, -80.0]), target, np.zeros(2), 20.0, stage, cone, False)
    assert not on and aim == pytest.approx(target)


def test_clear_turn_takes_a_big_turn_the_way_its_disc_keeps_clear():
    from geometry.planar import Circle

    pos, north = np.zeros(2), 0.0
    beside = [Circle((0.0, 30.0), 10.0)]  # 30 m to starboard: the starboard disc (25 m) reaches into it
    # 170 deg to starboard, the short way: into the obstacle, so to port, 90 deg at a time
    assert clear_turn(pos, north, math.radians(170.0), 25.0, beside, 10.0) == pytest.approx(-math.pi / 2)
    # the same turn with nothing there, or to port anyway, or a turn of under 90 deg: as asked
    assert clear_turn(pos, north, math.radians(170.0), 25.0, [], 10.0) == pytest.approx(math.radians(170.0))
    assert clear_turn(pos, north, math.radians(-170.0), 25.0, beside, 10.0) == pytest.approx(math.radians(-170.0))
    assert clear_turn(pos, north, math.radians(80.0), 25.0, beside, 10.0) == pytest.approx(math.radians(80.0))
    # both ways blocked, the port one the worse: the short way, as asked
    both = [Circle((0.0, 30.0), 10.0), Circle((0.0, -25.0), 5.0)]
    assert clear_turn(pos, north, math.radians(170.0), 25.0, both, 10.0) == pytest.approx(math.radians(170.0))


def test_clear_approach_turns_the_line_off_the_current_to_clear_the_chart():
    from geometry.planar import Circle, segment_clearance

    chart = [Circle((60.0, 50.0), 30.0)]  # obstacle 0 of the default chart
    c = 0.2 * np.array([math.cos(math.radians(200.0)), math.sin(math.radians(200.0))])  # towards 200 deg
    # open water, or a line already clear: the current's own direction
    assert clear_approach(np.array([-50.0, 30.0]), c, 40.0, math.radians(45.0), [], 10.0) == pytest.approx(c / 0.2)
    assert clear_approach(np.array([-50.0, 30.0]), c, 40.0, math.radians(45.0), chart, 10.0) == pytest.approx(c / 0.2)
    # N 90 E 100: 40 m down-current passes 7 m from obstacle 0; turned 5 deg to port (195 deg), 10.6 m
    t = np.array([90.0, 100.0])
    assert segment_clearance(tuple(t), tuple(t + 40.0 * c / 0.2), chart) < 10.0
    d = clear_approach(t, c, 40.0, math.radians(45.0), chart, 10.0)
    assert d is not None and math.degrees(math.atan2(d[1], d[0])) % 360.0 == pytest.approx(195.0)
    assert segment_clearance(tuple(t), tuple(t + 40.0 * d), chart) >= 10.0
    # N 100 E 70, just up-current of it: no line within 45 deg of the current is clear (60-70 deg off are)
    assert clear_approach(np.array([100.0, 70.0]), c, 40.0, math.radians(45.0), chart, 10.0) is None
    assert clear_approach(np.array([100.0, 70.0]), c, 40.0, math.radians(70.0), chart, 10.0) is not None
    assert clear_approach(t, np.zeros(2), 40.0, math.radians(45.0), chart, 10.0) is None  # no current, no line
    # the line chosen is kept while it is clear and within the cone and 10 deg of the current, not chosen afresh
    keep = np.array([math.cos(math.radians(160.0)), math.sin(math.radians(160.0))])  # 40 deg off, clear
    assert clear_approach(t, c, 40.0, math.radians(45.0), chart, 10.0, keep=keep) is keep
    far = np.array([math.cos(math.radians(140.0)), math.sin(math.radians(140.0))])  # 60 deg off: chosen afresh
    assert clear_approach(t, c, 40.0, math.radians(45.0), chart, 10.0, keep=far) == pytest.approx(d)
    blocked = c / 0.2  # the current's own, 7 m from obstacle 0: chosen afresh
    assert clear_approach(t, c, 40.0, math.radians(45.0), chart, 10.0, keep=blocked) == pytest.approx(d)


def test_a_guided_point_in_or_near_the_chart_is_refused():
    from harness.inproc import build_autopilot

    ap = build_autopilot()
    assert ap.guided_point_refusal(-50.0, 30.0) is None  # the tests' point, clear
    why = ap.guided_point_refusal(40.0, 40.0)  # 22 m from the centre of obstacle 0 (60, 50), radius 30
    assert why is not None and "inside a charted obstacle" in why
    why = ap.guided_point_refusal(60.0, 85.0)  # 5 m outside it: within the 10 m safety radius
    assert why is not None and "5.0 m from a charted obstacle" in why
    assert ap.guided_point_refusal(60.0, 91.0) is None  # 11 m outside


def test_a_guided_point_near_the_platform_is_refused_once_there_is_a_dock_estimate():
    from harness.inproc import build_autopilot

    ap = build_autopilot()
    assert ap.guided_point_refusal(275.0, 180.0) is None  # no dock report yet: nothing known of the platform
    assert ap.dock.update_report(0.0, (260.0, 180.0, 10.0), math.radians(20.0), 0.5, math.radians(2.0))
    ap.last_t = 1.0
    why = ap.guided_point_refusal(275.0, 180.0)  # 15 m from the dock: 5 m outside its 10 m keep-out
    assert why is not None and "5.0 m from the platform's keep-out" in why, why
    assert ap.guided_point_refusal(281.0, 180.0) is None  # 11 m outside it


# -- GUIDED targets -----------------------------------------------------------------------------------------
def _cmd_int(lat, lon, alt, frame=6):
    return SimpleNamespace(get_type=lambda: "COMMAND_INT", frame=frame, x=round(lat * 1e7),
                           y=round(lon * 1e7), z=alt)


def test_reposition_targets_in_both_command_forms():
    lat, lon = ned_to_geodetic(-50.0, 30.0, 36.8, -121.9)
    n, e, depth = reposition_target(_cmd_int(lat, lon, -5.0), LIMITS, 8.0)
    assert (n, e, depth) == (pytest.approx(-50.0, abs=0.02), pytest.approx(30.0, abs=0.02), 5.0)
    long_ = SimpleNamespace(get_type=lambda: "COMMAND_LONG", param5=lat, param6=lon, param7=float("nan"))
    n2, e2, d2 = reposition_target(long_, LIMITS, 8.0)
    assert (n2, e2) == (pytest.approx(n, abs=0.02), pytest.approx(e, abs=0.02)) and d2 == 8.0  # NaN: keep depth


@pytest.mark.parametrize("msg, why", [
    (_cmd_int(36.8, -121.9, -80.0), "INVALID_PARAM7"),  # below FS_MAX_DEPTH
    (_cmd_int(36.8, -121.9, 3.0), "INVALID_PARAM7"),  # above the surface
    (_cmd_int(37.5, -121.9, -5.0), "INVALID_PARAM5_X"),  # 78 km away
    (_cmd_int(36.8, -121.9, -5.0, frame=1), "global frame"),
    (SimpleNamespace(get_type=lambda: "COMMAND_LONG", param5=float("nan"), param6=0.0, param7=-5.0), "not a number"),
])
def test_bad_repositions_are_refused_with_the_reason(msg, why):
    with pytest.raises(TargetError, match=why):
        reposition_target(msg, LIMITS, 8.0)


def test_position_targets_local_and_global():
    local = SimpleNamespace(get_type=lambda: "SET_POSITION_TARGET_LOCAL_NED", type_mask=0b110111111000,
                            coordinate_frame=1, x=12.5, y=-7.25, z=6.0)
    assert position_target(local, LIMITS) == (pytest.approx(12.5), pytest.approx(-7.25), 6.0)
    lat, lon = ned_to_geodetic(100.0, 40.0, 36.8, -121.9)
    glob = SimpleNamespace(get_type=lambda: "SET_POSITION_TARGET_GLOBAL_INT", type_mask=0, coordinate_frame=6,
                           lat_int=round(lat * 1e7), lon_int=round(lon * 1e7), alt=-4.0)
    n, e, d = position_target(glob, LIMITS)
    assert (n, e, d) == (pytest.approx(100.0, abs=0.02), pytest.approx(40.0, abs=0.02), 4.0)
    velocity_only = SimpleNamespace(**{**local.__dict__, "type_mask": 0b111})
    with pytest.raises(TargetError, match="only position"):
        position_target(velocity_only, LIMITS)
    nan = SimpleNamespace(**{**local.__dict__, "x": float("nan")})
    with pytest.raises(TargetError):
        position_target(nan, LIMITS)


# -- standard modes, identity -------------------------------------------------------------------------------
def test_available_modes_enumerate_every_mode_once_with_its_number():
    msgs = standard_modes.available_modes(0)
    assert [m[1] for m in msgs] == list(range(1, len(MODES) + 1))  # mode_index 1..n
    assert all(m[0] == len(MODES) for m in msgs)  # number_modes
    assert {m[5].decode(): m[3] for m in msgs} == MODE_NUMBERS_BY_NAME
    assert standard_modes.available_modes(3) == [msgs[2]]
    assert standard_modes.available_modes(len(MODES) + 1) == []
    # the standard ones: AUTO is MISSION, HOMING SAFE_RECOVERY, HOLD ALTITUDE_HOLD; DOCKING none (as LAND,
    # QGroundControl would take it off its mode list)
    std = {m[5].decode(): m[2] for m in msgs}
    assert (std["AUTO"], std["HOMING"], std["DOCKING"], std["HOLD"], std["MANUAL"]) == (6, 5, 0, 4, 0)
    assert standard_modes.mode_for_standard(6).name == "AUTO"
    assert standard_modes.mode_for_standard(0) is None and standard_modes.mode_for_standard(8) is None
    assert standard_modes.mode_for_standard(7) is None
    assert standard_modes.current_mode(6, 3) == (5, 6, 3)


def test_identity_is_stable_per_system_and_carries_the_version():
    a, b, c = Identity.of(1, 0.0), Identity.of(1, 0.0), Identity.of(2, 0.0)
    assert a.uid == b.uid and a.uid2 == b.uid2 and a.uid != c.uid and a.uid != 0
    assert len(a.uid2) == 18 and len(a.custom_version) == 8
    assert a.flight_sw_version & 0xFF == 255 and (a.flight_sw_version >> 16) & 0xFF == 1  # 0.1.x, official
    unix_us, boot_ms = a.system_time(12.5)
    assert boot_ms == 12500 and unix_us > 1_600_000_000 * 10**6
