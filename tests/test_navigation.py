"""Navigation (autopilot/nav): trilateration, the LBL/DVL EKF, the dock estimator and USBL fixes, and the
configs/navigation.toml loader.

The EKF is driven with synthetic but realistic data generated here with seeded generators: a vehicle moving
through the water at 1.5 m/s on a curving path (turning circles drifting with the current, speed loss and
sideslip in the turns that the navigator does not know of), in a 0.2 m/s current towards 200 deg with a
slow Gauss-Markov part, depth 5-15 m; three beacons a few hundred metres apart at 45-55 m depth; one ping
every 2 s, the two-way travel computed on the moving vehicle, ranges c TWTT / 2 with 0.5 m noise, 5 %
outliers of +20-700 m, 10 % dropouts, each delivered at the first autopilot tick (10 Hz) after it arrived;
AHRS heading noise 0.5 deg with a 0.3 deg bias; DVL at 5 Hz valid 80 % of the time; the navigator gets
the commanded water speed (1.5 m/s) only. A second check runs the simulator's own LBL network and drifting
dock (sitl.lbl, sitl.dock) under the EKF (allowed in tests only).
"""
from __future__ import annotations

import ast
import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from autopilot.nav import (
    DockEstimator,
    DockParams,
    EkfParams,
    LblEkf,
    body_to_ned,
    trilaterate,
    usbl_relative,
    water_speed_from_rpm,
)
from configs.navigation import DEFAULT_NAVIGATION, load_navigation
from configs.schema import CONFIG_DIR, ConfigError

C = 1500.0
BEACONS = np.array([[0.0, 0.0, 50.0], [350.0, -100.0, 45.0], [150.0, 300.0, 55.0]])
T_RUN = 600.0
T_SILENT = 80.0  # ranges stop after T_RUN; the run goes on this long
TICK = 0.1


# ---------------------------------------------------------------------------------------------- data


def _truth(seed: int, t_end: float, dt: float = 0.02) -> dict:
    rng = np.random.default_rng(seed)
    n = int(round(t_end / dt)) + 1
    t = np.arange(n) * dt
    w = 2.0 * np.pi / 97.0
    psi = 0.3 + 0.02 * t + 0.5 * np.sin(w * t)
    r = 0.02 + 0.5 * w * np.cos(w * t)  # yaw rate, up to 0.05 rad/s
    u = 1.5 - 4.0 * r**2  # speed loss in turns (up to 1 cm/s)
    v = -0.4 * r  # sideslip (up to 2 cm/s)
    c0 = 0.2 * np.array([math.cos(math.radians(200.0)), math.sin(math.radians(200.0))])
    a = math.exp(-dt / 300.0)
    kick = rng.standard_normal((n, 2)) * 0.02 * math.sqrt(1.0 - a * a)
    gm = np.zeros((n, 2))
    for k in range(1, n):
        gm[k] = a * gm[k - 1] + kick[k]
    cur = c0 + gm
    vn = u * np.cos(psi) - v * np.sin(psi) + cur[:, 0]
    ve = u * np.sin(psi) + v * np.cos(psi) + cur[:, 1]
    pos = np.zeros((n, 2))
    pos[:, 0] = 160.0 + np.concatenate([[0.0], np.cumsum(0.5 * (vn[1:] + vn[:-1]) * dt)])
    pos[:, 1] = 60.0 + np.concatenate([[0.0], np.cumsum(0.5 * (ve[1:] + ve[:-1]) * dt)])
    depth = 10.0 + 5.0 * np.sin(2.0 * np.pi * t / 150.0)
    return {"t": t, "psi": psi, "u": u, "v": v, "cur": cur, "pos": pos, "depth": depth, "dt": dt}


def _at(tr: dict, tt: float) -> np.ndarray:
    return np.array([np.interp(tt, tr["t"], tr["pos"][:, 0]), np.interp(tt, tr["t"], tr["pos"][:, 1]),
                     np.interp(tt, tr["t"], tr["depth"])])


def _ranges(tr: dict, seed: int, t_end: float) -> list[tuple[float, float, int, float, bool]]:
    """(arrival time, ping time, beacon index, measured range, is outlier), sorted by arrival."""
    rng = np.random.default_rng(seed + 1000)
    out = []
    for tp in np.arange(0.0, t_end, 2.0):
        p0 = _at(tr, tp)
        for i, b in enumerate(BEACONS):
            z_drop, z_out, z_mag = rng.random(3)
            noise = 0.5 * rng.standard_normal()
            d_out = float(np.linalg.norm(b - p0))
            tb = tp + d_out / C
            tr_arr = tb + d_out / C
            for _ in range(4):  # the return leg ends where the vehicle is when it arrives
                tr_arr = tb + float(np.linalg.norm(_at(tr, tr_arr) - b)) / C
            if z_drop < 0.10:
                continue
            is_out = bool(z_out < 0.05)
            gross = 20.0 + 680.0 * z_mag if is_out else 0.0
            out.append((tr_arr, float(tp), i, 0.5 * C * (tr_arr - tp) + noise + gross, is_out))
    out.sort()
    return out


def _drive(seed: int, params: EkfParams, t_ranges: float = T_RUN, t_end: float = T_RUN + T_SILENT) -> dict:
    tr = _truth(seed, t_end + 5.0)
    rs = _ranges(tr, seed, t_ranges)
    rng = np.random.default_rng(seed + 2000)
    ekf = LblEkf(params)
    bias = math.radians(0.3)
    stride = int(round(TICK / tr["dt"]))
    log, results, health = [], [], []
    ri = 0
    for k in range(int(round(t_end / TICK)) + 1):
        t = k * TICK
        j = k * stride
        psi_m = tr["psi"][j] + bias + math.radians(0.5) * rng.standard_normal()
        ekf.predict(t, psi_m, 1.5)
        depth_m = tr["depth"][j] + 0.02 * rng.standard_normal()
        if k % 2 == 0:  # DVL at 5 Hz, valid 80 %
            valid = rng.random() >= 0.2
            noise = 0.01 * rng.standard_normal(2)
            if valid:
                psi, c = tr["psi"][j], tr["cur"][j]
                vb = (tr["u"][j] + math.cos(psi) * c[0] + math.sin(psi) * c[1] + noise[0],
                      tr["v"][j] - math.sin(psi) * c[0] + math.cos(psi) * c[1] + noise[1], 0.0)
                ekf.update_dvl(body_to_ned(vb, 0.0, 0.0, psi_m), 0.01)
            else:
                ekf.update_dvl((math.nan, math.nan, math.nan), 0.01)  # what an invalid sample carries
        while ri < len(rs) and rs[ri][0] <= t:
            _, tp, i, rm, is_out = rs[ri]
            ri += 1
            res = ekf.update_range(rm, 0.5, BEACONS[i], depth_m, tp, t, beacon_id=i)
            results.append((t, is_out, res))
        if ekf.initialised:
            e = ekf.position - tr["pos"][j]
            log.append((t, e[0], e[1], ekf.position_sigma(), *(ekf.current - tr["cur"][j])))
        if k % 10 == 0:
            health.append((t, ekf.health(t), ekf.lost(t)))
    return {"ekf": ekf, "log": np.array(log), "results": results, "health": health}


@pytest.fixture(scope="module")
def nav_cfg():
    return load_navigation()


@pytest.fixture(scope="module")
def run(nav_cfg):
    return _drive(7, EkfParams(**nav_cfg.ekf))


# ---------------------------------------------------------------------------------------------- trilateration


def _true_ranges(p, depth, beacons):
    return np.linalg.norm(beacons - np.array([p[0], p[1], depth]), axis=1)


def _in_network(rng: np.random.Generator, clearance_m: float = 0.0) -> np.ndarray:
    """A point in the beacons' triangle (where an LBL network is laid out to work), at least clearance_m
    from every beacon horizontally."""
    while True:
        a, b = rng.random(2)
        if a + b > 1.0:
            a, b = 1.0 - a, 1.0 - b
        p = BEACONS[0, :2] + a * (BEACONS[1, :2] - BEACONS[0, :2]) + b * (BEACONS[2, :2] - BEACONS[0, :2])
        if np.min(np.hypot(*(BEACONS[:, :2] - p).T)) >= clearance_m:
            return p

@pytest.mark.slow
def test_trilateration_clean_ranges_within_1p5_m():
    """0.5 m range noise, no outliers, anywhere in the network's triangle. A 3-range fit's error is a Gaussian
    tail of scale ~0.5 m (larger near a beacon, whose slant range is then mostly the beacon's depth): 95 % of
    single-ping fits and 99 % of two-ping fits (the initialisation window) are within 1.5 m, and the errors
    follow the fit's a-priori covariance (mean NEES ~2: the solver reaches the Cramer-Rao bound)."""
    rng = np.random.default_rng(1)
    errs, errs2, covered, nees = [], [], [], []
    for _ in range(400):
        p = _in_network(rng)
        depth = rng.uniform(0.0, 30.0)
        rho = _true_ranges(p, depth, BEACONS) + 0.5 * rng.standard_normal(3)
        res = trilaterate(rho, BEACONS, depth, 0.5)
        assert res.ok, res.reason
        e = res.position - p
        errs.append(float(np.hypot(*e)))
        covered.append(errs[-1] <= 3.0 * res.sigma_m)
        raw = trilaterate(rho, BEACONS, depth, 0.5, scale_covariance=False)
        nees.append(float(e @ np.linalg.solve(raw.covariance, e)))
        six = np.vstack([BEACONS, BEACONS])
        rho6 = _true_ranges(p, depth, six) + 0.5 * rng.standard_normal(6)
        res6 = trilaterate(rho6, six, depth, 0.5, beacon_ids=[0, 1, 2, 0, 1, 2])
        assert res6.ok, res6.reason
        errs2.append(float(np.hypot(*(res6.position - p))))
    errs, errs2 = np.array(errs), np.array(errs2)
    print(f"trilateration with 0.5 m noise: 3 ranges rms {np.sqrt(np.mean(errs**2)):.2f} m, 95th percentile "
          f"{np.percentile(errs, 95):.2f} m, max {errs.max():.2f} m, 3-sigma covers {100 * np.mean(covered):.1f} %, "
          f"mean NEES {np.mean(nees):.2f}; 6 ranges (two pings) rms {np.sqrt(np.mean(errs2**2)):.2f} m, 99th "
          f"percentile {np.percentile(errs2, 99):.2f} m, max {errs2.max():.2f} m")
    assert np.sqrt(np.mean(errs**2)) < 1.0 and np.percentile(errs, 95) < 1.5
    assert np.percentile(errs2, 99) < 1.5
    assert np.mean(covered) > 0.97
    assert 1.7 < np.mean(nees) < 2.3
    # exact ranges: exact anywhere, also far outside the network (the linear start picks the right mirror image)
    for _ in range(100):
        p = rng.uniform([-600.0, -600.0], [900.0, 900.0])
        depth = rng.uniform(0.0, 30.0)
        res = trilaterate(_true_ranges(p, depth, BEACONS), BEACONS, depth, 0.5)
        assert res.ok and np.allclose(res.position, p, atol=1e-5), (p, res)

@pytest.mark.slow
def test_trilateration_is_robust_to_one_outlier():
    rng = np.random.default_rng(2)
    four = np.vstack([BEACONS, [[420.0, 250.0, 40.0]]])
    found = 0
    for trial in range(200):
        p = _in_network(rng, 60.0)
        depth = rng.uniform(2.0, 20.0)
        if trial % 2 == 0:  # four beacons, one ping
            beacons, ids = four, [0, 1, 2, 3]
        else:  # three beacons, two pings: the same beacon twice
            beacons, ids = np.vstack([BEACONS, BEACONS]), [0, 1, 2, 0, 1, 2]
        rho = _true_ranges(p, depth, beacons) + 0.5 * rng.standard_normal(len(beacons))
        bad = int(rng.integers(len(beacons)))
        rho[bad] += rng.uniform(20.0, 700.0)
        res = trilaterate(rho, beacons, depth, 0.5, beacon_ids=ids)
        assert res.ok, res.reason
        assert res.outliers == (bad,) and not res.used[bad] and res.used.sum() == len(beacons) - 1
        assert res.residuals[bad] > 15.0  # the excluded range shows its gross error
        assert float(np.hypot(*(res.position - p))) < 1.5
        found += 1
    assert found == 200
    # without the leave-one-out repair the same kind of set gives a wrong (or refused) answer
    p, depth = np.array([200.0, 100.0]), 10.0
    rho = _true_ranges(p, depth, four)
    rho[1] += 60.0
    plain = trilaterate(rho, four, depth, 0.5, max_outliers=0)
    assert not plain.ok and "inconsistent" in plain.reason


def test_trilateration_three_ranges_detects_but_cannot_identify_an_outlier():
    p, depth = np.array([160.0, 60.0]), 10.0
    rho = _true_ranges(p, depth, BEACONS)
    rho[2] += 25.0
    res = trilaterate(rho, BEACONS, depth, 0.5)
    assert not res.ok and "inconsistent" in res.reason  # refused, never a wrong fix
    clean = trilaterate(_true_ranges(p, depth, BEACONS), BEACONS, depth, 0.5)
    assert clean.ok and np.allclose(clean.position, p, atol=1e-6) and clean.dof == 1


def test_trilateration_bad_inputs_and_geometry():
    p, depth = np.array([100.0, 50.0]), 10.0
    rho = _true_ranges(p, depth, BEACONS)
    # collinear beacons: mirror ambiguity -> refused
    line = np.array([[0.0, 0.0, 50.0], [100.0, 100.0, 50.0], [300.0, 300.0, 50.0]])
    res = trilaterate(_true_ranges(p, depth, line), line, depth)
    assert not res.ok and "degenerate" in res.reason
    # NaN / negative ranges are left out: with four beacons one bad entry leaves three good ones
    four = np.vstack([BEACONS, [[420.0, 250.0, 40.0]]])
    rho4 = _true_ranges(p, depth, four)
    for bad in (math.nan, -5.0, math.inf):
        r = rho4.copy()
        r[0] = bad
        res = trilaterate(r, four, depth, 0.5)
        assert res.ok and not res.used[0] and math.isnan(res.residuals[0])
        assert np.allclose(res.position, p, atol=1e-6)
    # too few
    assert not trilaterate(rho[:2], BEACONS[:2], depth).ok
    assert not trilaterate(rho, BEACONS, math.nan).ok
    # two ranges from the same beacon are not two beacons
    res = trilaterate(np.r_[rho[:2], rho[0]], BEACONS[[0, 1, 0]], depth, beacon_ids=[0, 1, 0])
    assert not res.ok and "distinct" in res.reason


# ---------------------------------------------------------------------------------------------- EKF


def test_ekf_position_error_and_consistency(run):
    log = run["log"]
    t = log[:, 0]
    assert t[0] < 10.0  # initialised by trilateration within the first ping cycles (0.4-8.3 s over 12 seeds)
    on = t <= T_RUN
    e = np.hypot(log[on, 1], log[on, 2])
    sig = log[on, 3]
    rms = float(np.sqrt(np.mean(e**2)))
    cover = float(np.mean(e <= 3.0 * sig))
    print(f"EKF over {T_RUN:.0f} s: position error rms {rms:.2f} m, max {e.max():.2f} m, "
          f"3-sigma covers {100 * cover:.1f} %, mean sigma {sig.mean():.2f} m, init at {t[0]:.1f} s")
    assert rms < 2.0
    assert cover > 0.95


def test_ekf_gates_outliers_and_keeps_good_ranges(run):
    post = [(o, r) for _, o, r in run["results"] if r.reason in ("ok", "gate")]
    outliers = [r for o, r in post if o]
    good = [r for o, r in post if not o]
    out_rej = np.mean([not r.accepted for r in outliers])
    good_rej = np.mean([not r.accepted for r in good])
    h = run["ekf"].health()
    print(f"ranges after init: {len(good)} good ({100 * good_rej:.2f} % rejected), {len(outliers)} outliers "
          f"({100 * out_rej:.1f} % rejected); health counts {h.ranges_accepted} accepted, {h.ranges_rejected} "
          f"rejected {h.rejected_by_reason}")
    assert len(outliers) >= 20
    assert out_rej >= 0.90
    assert good_rej < 0.05
    # every rejection is counted (an outlier dropped by the initialising fit was "pending" when it came)
    by_reason = h.rejected_by_reason
    assert h.ranges_rejected == sum(by_reason.values())
    assert by_reason["gate"] == sum(1 for _, _, r in run["results"] if r.reason == "gate")
    rejected_now = sum(1 for _, _, r in run["results"] if not r.accepted and r.reason != "pending")
    pending = sum(1 for _, _, r in run["results"] if r.reason == "pending")
    assert rejected_now <= h.ranges_rejected <= rejected_now + pending
    assert h.ranges_accepted + h.ranges_rejected <= len(run["results"])
    assert h.dvl_rejected > 0 and h.dvl_accepted > 0  # the invalid (NaN) DVL samples were refused


def test_ekf_current_converges(run):
    log = run["log"]
    late = (log[:, 0] > 300.0) & (log[:, 0] <= T_RUN)
    err = np.hypot(log[late, 4], log[late, 5])
    print(f"current error over 300-600 s: mean {err.mean():.3f} m/s, max {err.max():.3f} m/s")
    assert err.max() < 0.05


def test_ekf_health_degrades_and_lost_after_silence(run, nav_cfg):
    silence = nav_cfg.max_silence_s
    rows = run["health"]
    before = [h for t, h, _ in rows if 100.0 <= t <= T_RUN]
    assert min(h.accepted_range_rate_hz for h in before) > 0.5  # ~1.3 accepted per second
    assert all(h.time_since_range_s < 10.0 for h in before)
    assert not any(lost for t, _, lost in rows if 10.0 <= t <= T_RUN)
    after = [(t, h, lost) for t, h, lost in rows if t > T_RUN + 1.0]
    sig = [h.position_sigma_m for _, h, _ in after]
    assert all(b > a for a, b in zip(sig, sig[1:]))  # grows without ranges
    sig_on = np.mean([h.position_sigma_m for h in before])
    last_rx = max(t for t, _, r in run["results"] if r.accepted)
    for t, h, lost in after:
        assert h.time_since_range_s == pytest.approx(t - last_rx)
        assert lost == (t - last_rx > silence)
        if t - last_rx > nav_cfg.ekf["health_window_s"]:
            assert h.accepted_range_rate_hz == 0.0
    print(f"ranges stop at {T_RUN:.0f} s: sigma {sig_on:.2f} m with ranges -> {sig[-1]:.2f} m after "
          f"{after[-1][0] - last_rx:.0f} s; lost after {silence:.0f} s of silence")
    assert sig[-1] > 2.0 * sig_on
    ekf = run["ekf"]
    assert ekf.lost(T_RUN + 5.0, max_silence_s=1.0)  # the failsafe's own thresholds win
    assert ekf.lost(None, max_silence_s=1e6, max_sigma_m=0.1)


def test_ekf_bad_measurements_are_rejected_and_counted():
    ekf = LblEkf()
    ekf.predict(0.0, 0.0, 1.5)
    rho = _true_ranges((100.0, 50.0), 10.0, BEACONS)
    for i in range(3):
        ekf.update_range(rho[i], 0.5, BEACONS[i], 10.0, -0.3, 0.0, beacon_id=i)
    assert ekf.initialised
    x0, p0 = ekf.x.copy(), ekf.P.copy()
    bad = [
        dict(range_m=math.nan),
        dict(range_m=-3.0),
        dict(range_m=0.0),
        dict(range_m=math.inf),
        dict(range_m=1e6),  # beyond max_range_m
        dict(beacon_ned=(math.nan, 0.0, 50.0)),
        dict(beacon_ned=(1.0, 2.0)),  # wrong shape
        dict(beacon_ned="abc"),
        dict(vehicle_depth_m=math.nan),
        dict(ping_time_s=1.0, rx_time_s=0.5),  # received before the ping
        dict(ping_time_s=math.nan),
        dict(ping_time_s=-100.0, rx_time_s=-99.0),  # stale
        dict(range_m=None),
    ]
    base = dict(range_m=float(rho[0]), sigma_m=0.5, beacon_ned=BEACONS[0], vehicle_depth_m=10.0,
                ping_time_s=-0.3, rx_time_s=0.0)
    for b in bad:
        res = ekf.update_range(**{**base, **b})
        assert not res.accepted and res.reason in ("invalid", "stale"), b
    h = ekf.health()
    assert h.ranges_rejected == len(bad)
    assert h.rejected_by_reason == {"invalid": len(bad) - 1, "stale": 1}
    assert np.array_equal(ekf.x, x0) and np.array_equal(ekf.P, p0)  # untouched
    # a NaN sigma falls back to the floor and the range is still used
    assert ekf.update_range(**{**base, "sigma_m": math.nan}).accepted
    # DVL and position fixes
    assert not ekf.update_dvl((math.nan, 0.0, 0.0))
    assert not ekf.update_dvl((50.0, 0.0))  # implausible
    assert not ekf.update_dvl("x")
    assert not ekf.update_position((math.nan, 1.0), np.eye(2))
    assert not ekf.update_position((1.0, 1.0), -np.eye(2))
    assert not ekf.update_position((1.0, 1.0), [[1.0, math.nan], [0.0, 1.0]])
    h = ekf.health()
    assert (h.dvl_rejected, h.fixes_rejected) == (3, 3)
    # inputs of predict
    ekf.predict(0.1, math.nan, 1.5)
    ekf.predict(0.2, 0.0, math.inf)
    ekf.predict(0.1, 0.0, 1.5)  # time backwards: ignored
    assert ekf.health().input_faults == 3 and ekf.t == pytest.approx(0.2)
    assert np.all(np.isfinite(ekf.x)) and np.all(np.isfinite(ekf.P))


def test_ekf_relearns_the_current_when_the_speed_map_fails():
    """The caller keeps saying 1.5 m/s but the vehicle makes 0.5 m/s through the water (a fouled propeller):
    the DVL disagrees by 1 m/s, beyond the gate, so its samples are refused until dvl_reset_count in a row
    reset the current's covariance; the current then absorbs the error and the ground velocity is right."""
    ekf = LblEkf()
    ekf.predict(0.0, 0.0, 1.5)
    ekf.update_position((0.0, 0.0), np.eye(2))
    cur = np.array([0.1, -0.15])
    for k in range(1, 301):  # 60 s at 5 Hz, settled on the true speed first
        t = 0.2 * k
        speed_true = 1.5 if t < 20.0 else 0.5
        ekf.predict(t, 0.0, 1.5)
        ekf.update_dvl((speed_true + cur[0], cur[1], 0.0), 0.01)
    h = ekf.health()
    assert h.current_resets == 1 and h.dvl_rejected >= 25
    assert np.allclose(ekf.ground_velocity, (0.5 + cur[0], cur[1]), atol=0.02)
    assert EkfParams(dvl_reset_count=0).dvl_reset_count == 0
    with pytest.raises(ValueError):
        EkfParams(dvl_reset_count=2.5)


def test_ekf_not_initialised_without_three_beacons():
    ekf = LblEkf()
    rho = _true_ranges((100.0, 50.0), 10.0, BEACONS)
    for k in range(10):
        t = 2.0 * k
        ekf.predict(t + 0.3, 0.0, 0.0)
        for i in (0, 1):
            res = ekf.update_range(rho[i], 0.5, BEACONS[i], 10.0, t, t + 0.3, beacon_id=i)
            assert res.reason == "pending" and not res.accepted
    assert not ekf.initialised and ekf.lost() and math.isinf(ekf.health().position_sigma_m)
    # the third beacon completes the set
    res = ekf.update_range(rho[2], 0.5, BEACONS[2], 10.0, 18.0, 18.3, beacon_id=2)
    assert res.accepted and res.reason == "init" and ekf.initialised
    assert np.allclose(ekf.position, (100.0, 50.0), atol=0.5)
    assert not ekf.lost()


def test_range_is_evaluated_at_the_two_way_travel_midpoint():
    """A vehicle at 2 m/s, exact ranges with a 0.6 s travel: the filter carries its position back to the
    midpoint, so the innovations are ~0; evaluated at the reception time they would be ~0.6 m."""
    speed, heading = 2.0, 0.0
    ekf = LblEkf(EkfParams(current_walk_m_s_sqrt_s=0.0, initial_current_sigma_m_s=1e-4))
    p0 = np.array([100.0, 200.0])
    ekf.predict(0.0, heading, speed)
    ekf.update_position(p0, np.eye(2) * 1e-4)
    far = np.array([[550.0, 200.0, 30.0], [100.0, 650.0, 30.0], [-350.0, 200.0, 30.0]])
    innov, naive = [], []
    t = 0.0
    for k in range(1, 40):
        tp = 0.5 * k
        pos = lambda tt: np.r_[p0 + speed * np.array([1.0, 0.0]) * tt, 10.0]  # noqa: E731
        i = k % 3
        b = far[i]
        t_b = tp + np.linalg.norm(b - pos(tp)) / C
        t_r = t_b
        for _ in range(6):
            t_r = t_b + np.linalg.norm(pos(t_r) - b) / C
        rng_m = 0.5 * C * (t_r - tp)
        while t < t_r:
            t += 0.02
            ekf.predict(t, heading, speed)
        res = ekf.update_range(rng_m, 0.5, b, 10.0, tp, t, beacon_id=i)
        assert res.accepted
        innov.append(res.innovation_m)
        naive.append(rng_m - np.linalg.norm(pos(t) - b))
    print(f"midpoint evaluation: |innovation| max {np.max(np.abs(innov)):.3f} m; at reception time it "
          f"would be up to {np.max(np.abs(naive)):.2f} m")
    assert np.max(np.abs(innov)) < 0.05
    assert np.max(np.abs(naive)) > 0.5


def _continue(ekf: LblEkf, tr: dict, rs: list, t0: float, t1: float, seed: int = 5) -> list[tuple[float, object]]:
    """Drive ekf from t0 to t1 on the truth tr and the ranges rs (no DVL); [(t, RangeResult)]."""
    rng = np.random.default_rng(seed)
    rs = [r for r in rs if r[0] > t0]
    out, ri = [], 0
    for k in range(round(t0 / TICK) + 1, round(t1 / TICK) + 1):
        t = k * TICK
        j = round(t / tr["dt"])
        ekf.predict(t, tr["psi"][j] + math.radians(0.5) * rng.standard_normal(), 1.5)
        while ri < len(rs) and rs[ri][0] <= t:
            _, tp, i, rm, _ = rs[ri]
            ri += 1
            out.append((t, ekf.update_range(rm, 0.5, BEACONS[i], tr["depth"][j], tp, t, beacon_id=i)))
    return out


def test_ekf_reinitialises_after_divergence(nav_cfg):
    out = _drive(3, EkfParams(**nav_cfg.ekf), t_ranges=200.0, t_end=200.0)
    ekf = out["ekf"]
    assert ekf.reinits == 0  # 600 s with 5 % gross outliers: the check never fired on a sound filter
    # a diverged filter: its estimate 60 m off with a confident covariance -> every range fails the gate (set
    # the way a wrong correction would, so that the dead reckoning of the ranges before it stays continuous)
    tr = _truth(3, 400.0)
    ekf._set_position(ekf.position + 60.0, np.eye(2) * 0.1)
    res = _continue(ekf, tr, _ranges(tr, 3, 400.0), 200.0, 300.0)
    t_reinit = next(t for t, r in res if r.reason == "reinit")
    j = round(300.0 / tr["dt"])
    err = float(np.hypot(*(ekf.position - tr["pos"][j])))
    print(f"diverged by 60 m at 200 s: re-initialised at {t_reinit:.1f} s, error {err:.2f} m at 300 s")
    assert ekf.reinits == 1 and t_reinit - 200.0 < 10.0
    assert err < 2.0 and not ekf.lost()
    h = ekf.health()
    assert h.ranges_rejected == sum(h.rejected_by_reason.values()) and min(h.rejected_by_reason.values()) >= 0


def test_ekf_recovers_from_a_prior_far_in_its_tail(nav_cfg):
    """A start prior 18 m off (6 sigma of its 3 m) across beacon 1's line of sight: beacon 1's ranges pass
    the gate, the two others' fail, and the accepted ones cannot correct the error (sweep fixed_dock s24#32,
    a prior 3.7 sigma off, flew into an obstacle so). The check trilaterates the window and resets the filter."""
    tr = _truth(4, 120.0)
    ekf = LblEkf(EkfParams(**nav_cfg.ekf))
    ekf.predict(0.0, tr["psi"][0], 1.5)
    los = BEACONS[1, :2] - tr["pos"][0]
    across = np.array([-los[1], los[0]]) / np.hypot(*los)
    ekf.update_position(tr["pos"][0] + 18.0 * across, np.eye(2) * 9.0, 0.0)
    res = _continue(ekf, tr, _ranges(tr, 4, 120.0), 0.0, 60.0)
    passed = [i for i, (t, r) in enumerate(res) if r.accepted]
    t_reinit = next(t for t, r in res if r.reason == "reinit")
    j = round(60.0 / tr["dt"])
    err = float(np.hypot(*(ekf.position - tr["pos"][j])))
    print(f"prior 18 m off: {len(passed)} of {len(res)} ranges accepted, re-initialised at {t_reinit:.1f} s, "
          f"error {err:.2f} m at 60 s")
    assert len(passed) < len(res) and ekf.reinits == 1 and t_reinit < 10.0 and err < 2.0


@pytest.mark.slow
def test_a_prior_16_m_off_is_reset_in_flight_and_the_vehicle_keeps_clear_of_the_obstacle():
    """Sweep seed 277 fixed_dock #22: the start prior 16 m off (3.2 sigma of the sweep's 5 m) with 0.27 m/s of
    current. The range check's fit (0.3 m from the truth) disagreed with the filter by d^2 10-11, under the fix
    gate's 13.8, so nothing reset it, and the plan made from a position 14 m off took the hull into obstacle 0
    at 32 s. With reinit_gate (95 %) the filter is reset within the first seconds and the run docks."""
    from harness.families import load_families
    from harness.inproc import Job, job_scenario, run_scenario

    sc, sw = load_families()["fixed_dock"]
    seen: dict[str, float] = {}

    def probe(world, ap, out):
        if world.t_s <= 30.0:
            seen["err_30"] = float(np.hypot(ap.ekf.position[0] - world.x[6], ap.ekf.position[1] - world.x[7]))
        seen["reinits"] = ap.ekf.reinits

    res = run_scenario(job_scenario(Job("fixed_dock", 277, 22, str(sc), str(sw))), probe=probe, truth=False)
    assert res["docked"], res["reason"]
    assert seen["reinits"] >= 1 and seen["err_30"] < 2.0


# ---------------------------------------------------------------------------------------------- against sitl


def test_ekf_with_the_simulators_lbl_network_and_drifting_dock():
    """The simulator's LBL network (TWTT on the moving vehicle, its noise, outliers and dropouts) with the
    default scenario's dock nodes as beacons: they drift with the dock by up to 1 m while the positions
    the ranges carry stay at the dock's mean pose (hence beacon_position_sigma_m)."""
    from configs.scenario import load_scenario
    from sitl.dock import DockPlatform
    from sitl.lbl import LblNetwork

    sc = load_scenario()
    t_end = 300.0
    tr = _truth(11, t_end + 5.0)
    tr["pos"] -= tr["pos"][0]  # start at the scenario's start, the origin
    lbl = LblNetwork(sc.lbl, np.random.default_rng(21))
    dock = DockPlatform(sc.dock, np.random.default_rng(22))
    rng = np.random.default_rng(23)
    ekf = LblEkf(EkfParams(**load_navigation().ekf))
    errs, cover, post = [], [], []
    for k in range(int(round(t_end / tr["dt"])) + 1):
        t = k * tr["dt"]
        p3 = (tr["pos"][k, 0], tr["pos"][k, 1], tr["depth"][k])
        lbl.set_beacon_positions(dock.update(t, p3).beacons_ned)
        ekf.predict(t, tr["psi"][k] + math.radians(0.3 + 0.5 * rng.standard_normal()), 1.5)
        for r in lbl.update(t, p3):
            res = ekf.update_range(r.range_m, r.sigma_m, r.beacon_pos_ned, p3[2], r.ping_time_s, r.time_s,
                                   beacon_id=r.beacon_id)
            if res.reason in ("ok", "gate"):
                post.append((r.truth_outlier, res.accepted))
        if ekf.initialised and k % 25 == 0:
            e = float(np.hypot(*(ekf.position - tr["pos"][k])))
            errs.append(e)
            cover.append(e <= 3.0 * ekf.position_sigma())
    errs = np.array(errs)
    rms = float(np.sqrt(np.mean(errs**2)))
    out_rej = np.mean([not a for o, a in post if o])
    good_rej = np.mean([not a for o, a in post if not o])
    print(f"with sitl.lbl + drifting dock nodes, no DVL, 300 s: rms {rms:.2f} m, 3-sigma covers "
          f"{100 * np.mean(cover):.1f} %, outliers rejected {100 * out_rej:.0f} %, good rejected "
          f"{100 * good_rej:.2f} %")
    assert rms < 1.5 and np.mean(cover) > 0.9 and out_rej >= 0.9 and good_rej < 0.05


# ---------------------------------------------------------------------------------------------- dock, USBL


def test_usbl_position_matches_geometry():
    dock_pos = np.array([260.0, 180.0, 10.0])
    est = DockEstimator(DockParams(mode="latest"))
    assert est.estimate(0.0) is None and est.vehicle_from_usbl(0.0, 10.0, 0.0, 0.0, 0.1, 0.01, 0.01) is None
    assert est.update_report(100.0, dock_pos, math.radians(20.0), 0.3, math.radians(0.5),
                             [(3, dock_pos), (1, dock_pos + (1.0, 2.0, 0.0))], 3)
    vehicle = dock_pos + np.array([-30.0, -12.0, -2.0])  # 2 m shallower than the dock
    rel = vehicle - dock_pos
    horiz = math.hypot(rel[0], rel[1])
    r, brg, el = float(np.linalg.norm(rel)), math.atan2(rel[1], rel[0]), math.atan2(-rel[2], horiz)
    assert el > 0.0  # positive: the vehicle is above the dock
    fix = est.vehicle_from_usbl(100.0, r, brg, el, 0.1, math.radians(1.0), math.radians(1.0))
    assert np.allclose(fix.position_ned, vehicle, atol=1e-9) and np.allclose(fix.relative_ned, rel, atol=1e-9)
    # covariance: first order of the map, checked by Monte Carlo, plus the dock's
    rng = np.random.default_rng(4)
    n = 200000
    s = (0.1, math.radians(1.0), math.radians(1.0))
    rr, bb, ee = (x + sx * rng.standard_normal(n) for x, sx in zip((r, brg, el), s))
    pts = np.c_[rr * np.cos(ee) * np.cos(bb), rr * np.cos(ee) * np.sin(bb), -rr * np.sin(ee)]
    mc = np.cov(pts.T)
    assert np.allclose(fix.relative_cov, mc, rtol=0.02, atol=2e-3)
    assert np.allclose(fix.covariance - fix.relative_cov, np.diag([0.09, 0.09, 0.01]))
    # straight below, straight ahead: closed forms
    v, _ = usbl_relative(10.0, math.pi / 2, 0.0, 0.1, 0.01, 0.01)
    assert np.allclose(v, (0.0, 10.0, 0.0), atol=1e-12)
    v, _ = usbl_relative(5.0, 0.3, -math.pi / 2, 0.1, 0.01, 0.01)
    assert np.allclose(v, (0.0, 0.0, 5.0), atol=1e-12)  # elevation -90 deg: 5 m deeper
    for bad in ((-1.0, 0.0, 0.0), (math.nan, 0.0, 0.0), (5.0, 0.0, 2.0)):
        assert usbl_relative(*bad, 0.1, 0.01, 0.01) is None
    # the report's nodes move with the estimate; a stale estimate gives no fix
    e = est.estimate(110.0)
    assert e.age_s == pytest.approx(10.0) and np.allclose(e.nodes[1], dock_pos + (1.0, 2.0, 0.0))
    assert e.position_sigma_m > 0.3 and not e.stale
    assert np.allclose(e.to_ned(e.to_dock(vehicle)), vehicle)
    assert e.to_dock(dock_pos + 5.0 * np.array([math.cos(e.heading_rad), math.sin(e.heading_rad), 0.0]))[0] \
        == pytest.approx(5.0)
    assert est.vehicle_from_usbl(100.0 + 61.0, r, brg, el, 0.1, 0.01, 0.01) is None
    assert not est.update_report(90.0, dock_pos, 0.0)  # older than the latest
    assert not est.update_report(120.0, (math.nan, 0.0, 0.0), 0.0)
    assert est.rejected == 2


def test_usbl_fix_against_the_simulators_dock_and_into_the_ekf():
    from configs.scenario import load_scenario
    from sitl.dock import DockPlatform

    sc = load_scenario()
    dock = DockPlatform(sc.dock, np.random.default_rng(31), np.random.default_rng(32))
    est = DockEstimator(DockParams(**load_navigation().dock))
    ekf = LblEkf()
    start = np.array([240.0, 150.0])  # ~36 m from the dock: within the USBL's 50 m
    heading = math.radians(40.0)
    vel = 0.5 * np.array([math.cos(heading), math.sin(heading)])
    errs_usbl, errs_ekf = [], []
    for k in range(0, 3001):
        t = 0.02 * k
        p = start + vel * t
        ekf.predict(t, heading, 0.5)
        step = dock.update(t, (p[0], p[1], 8.0))
        _feed_report(est, step.report)
        if step.usbl is not None:
            u = step.usbl
            fix = est.vehicle_from_usbl(u.time_s, u.range_m, u.bearing_rad, u.elevation_rad, u.range_sigma_m,
                                        u.bearing_sigma_rad, u.elevation_sigma_rad)
            if fix is None:
                continue
            errs_usbl.append(float(np.linalg.norm(fix.position_ned - (p[0], p[1], 8.0))))
            assert ekf.update_position(fix.position_ned, fix.covariance, fix.time_s)
            errs_ekf.append(float(np.hypot(*(ekf.position - p))))
    assert ekf.initialised and ekf.fixes_accepted == len(errs_ekf) >= 50  # the first fix initialised it
    print(f"USBL through the dock estimator: error rms {np.sqrt(np.mean(np.square(errs_usbl))):.2f} m; "
          f"EKF on USBL fixes: final error {errs_ekf[-1]:.2f} m")
    assert max(errs_usbl) < 2.5 and np.sqrt(np.mean(np.square(errs_usbl))) < 1.2
    assert np.mean(errs_ekf[10:]) < 1.0


def test_dock_heading_rate_decays_over_lost_reports():
    """The heading rate is Gauss-Markov (heading_rate_tau_s): carried over a long gap without reports, the
    predicted heading turns by tau (1 - exp(-gap / tau)) x rate, not gap x rate; tau = 0 is the constant rate."""
    rate = math.radians(0.5)
    ests = {tau: DockEstimator(DockParams(heading_rate_tau_s=tau)) for tau in (0.0, 30.0)}
    for k in range(31):  # 300 s of reports every 10 s of a dock turning at 0.5 deg/s
        for est in ests.values():
            assert est.update_report(10.0 * k, (0.0, 0.0, 10.0), rate * 10.0 * k, 0.3, math.radians(0.5))
    h_end = rate * 300.0
    for tau, est in ests.items():
        learnt = est.estimate(300.0).heading_rate_rad_s  # the Gauss-Markov model learns a constant rate ~12 % low
        assert math.isclose(learnt, rate, rel_tol=0.01 if tau == 0.0 else 0.2)
        p = est.estimate(360.0)  # 60 s later, no report since
        q = est.pose(360.0)
        assert q.heading_rad == p.heading_rad and q.heading_rate_rad_s == p.heading_rate_rad_s
        turned = (p.heading_rad - h_end + math.pi) % (2.0 * math.pi) - math.pi
        expected = 60.0 if tau == 0.0 else tau * (1.0 - math.exp(-2.0))  # 60 s against 26 s of the rate
        assert math.isclose(turned, expected * learnt, rel_tol=0.05), (tau, turned)
        assert math.isclose(p.heading_rate_rad_s, learnt * (1.0 if tau == 0.0 else math.exp(-2.0)), rel_tol=0.05)


def test_dock_filter_tracks_the_wander_better_than_the_latest_report():
    from configs.scenario import load_scenario
    from sitl.dock import DockPlatform

    sc = load_scenario()
    stats = {}
    for mode in ("latest", "filter"):
        dock = DockPlatform(sc.dock, np.random.default_rng(41))
        est = DockEstimator(DockParams(**{**load_navigation().dock, "mode": mode}))
        pe, he, pc, hc = [], [], [], []
        for k in range(int(2000 / 0.2)):
            t = 0.2 * k
            s = dock.update(t, (0.0, 0.0, 8.0))
            _feed_report(est, s.report)
            if k % 5 == 0 and t > 30.0:
                e = est.estimate(t)
                dp = float(np.hypot(*(e.position_ned[:2] - s.pose.position_ned[:2])))
                dh = abs((e.heading_rad - s.pose.heading_rad + math.pi) % (2 * math.pi) - math.pi)
                pe.append(dp), he.append(dh), pc.append(dp <= 3 * e.position_sigma_m)
                hc.append(dh <= 3 * e.heading_sigma_rad)
        stats[mode] = (np.sqrt(np.mean(np.square(pe))), math.degrees(np.sqrt(np.mean(np.square(he)))),
                       np.mean(pc), np.mean(hc))
    print("dock pose, rms position m / heading deg / 3-sigma cover: "
          + "; ".join(f"{m} {p:.2f} / {h:.2f} / {c:.2f}, {d:.2f}" for m, (p, h, c, d) in stats.items()))
    assert stats["filter"][1] < stats["latest"][1] and stats["filter"][0] < stats["latest"][0] + 0.02
    assert stats["filter"][0] < 0.5 and stats["filter"][1] < 1.5
    assert min(stats["filter"][2:]) > 0.95 and min(stats["latest"][2:]) > 0.95

@pytest.mark.slow
def test_dock_heading_multiple_model_stills_a_fixed_dock_and_follows_a_turning_one():
    """The dock's heading is an interacting multiple model (a wandering and a still dock): a seabed dock's
    heading averages the reports' noise down (the wandering model alone chases it with a rate), a turning
    dock stays with the wandering model and is followed as well as before."""
    from configs.scenario import load_scenario
    from sitl.dock import DockPlatform

    nav = load_navigation().dock
    for path, still_wins in ((CONFIG_DIR / "scenarios" / "fixed_dock.toml", True), (None, False)):
        sc = load_scenario(path) if path else load_scenario()
        rms = {}
        for still in (0.0, nav["heading_still_accel_rad_s2_sqrt_s"]):
            dock = DockPlatform(sc.dock, np.random.default_rng(47))
            est = DockEstimator(DockParams(**{**nav, "heading_still_accel_rad_s2_sqrt_s": still}))
            he = []
            for k in range(int(1500 / 0.5)):
                t = 0.5 * k
                s = dock.update(t, (0.0, 0.0, 8.0))
                _feed_report(est, s.report)
                if t > 100.0:
                    e = est.estimate(t)
                    he.append((e.heading_rad - s.pose.heading_rad + math.pi) % (2 * math.pi) - math.pi)
            rms[still > 0.0] = math.degrees(float(np.sqrt(np.mean(np.square(he)))))
            if still > 0.0:
                mu_still = est._ch[2].mu[1]
        print(f"{path and path.name or 'dock.toml'}: heading rms {rms[False]:.2f} deg alone, {rms[True]:.2f} IMM; "
              f"P(still) {mu_still:.3f}")
        if still_wins:
            assert mu_still > 0.9 and rms[True] < 0.5 * rms[False]
        else:
            assert mu_still < 0.5 and rms[True] < 1.05 * rms[False]


def test_dock_heading_fixes_with_the_usbl_hold_a_turning_dock_between_reports():
    """The dock's compass sent with each USBL fix (1 Hz) updates the heading between the 10 s reports: a dock
    yawing at up to ~1 deg/s is followed to a fraction of a degree instead of degrees. Out-of-order or broken
    heading fixes are counted and not used; a report older than the latest heading fix leaves the heading."""
    from configs.scenario import load_scenario
    from sitl.dock import DockPlatform

    sc = load_scenario()
    rms = {}
    for with_fixes in (False, True):
        dock = DockPlatform(sc.dock, np.random.default_rng(53), np.random.default_rng(54))
        est = DockEstimator(DockParams(**load_navigation().dock))
        he = []
        for k in range(int(900 / 0.1)):
            t = 0.1 * k
            step = dock.update(t, (sc.dock.north_m - 30.0, sc.dock.east_m, 10.0))  # within the USBL's range
            _feed_report(est, step.report)
            if with_fixes and step.usbl is not None:
                u = step.usbl
                assert est.update_heading(u.time_s, u.dock_heading_rad, u.dock_heading_sigma_rad) == (est.reports > 0)
            if t > 100.0 and k % 5 == 0:
                e = est.estimate(t)
                he.append((e.heading_rad - step.pose.heading_rad + math.pi) % (2 * math.pi) - math.pi)
        rms[with_fixes] = math.degrees(float(np.sqrt(np.mean(np.square(he)))))
    print(f"turning dock heading rms: reports only {rms[False]:.2f} deg, with 1 Hz USBL headings {rms[True]:.2f}")
    assert rms[True] < 0.5 and rms[True] < 0.5 * rms[False]
    n = est.heading_rejected
    t_last = est._ch[2].t
    assert not est.update_heading(t_last - 1.0, 0.0, 0.01) and not est.update_heading(t_last + 1.0, math.nan, 0.01)
    assert not est.update_heading(t_last + 1.0, 0.0, 0.0) and est.heading_rejected == n + 3
    assert est.update_heading(t_last + 1.0, 0.3, 0.01)
    h = est.estimate(t_last + 1.0).heading_rad
    rep = est._latest
    assert est.update_report(t_last + 0.5, rep.position, -1.0, 0.3, 0.01)  # valid, older than the heading fix
    assert est.estimate(t_last + 1.0).heading_rad == h


# ---------------------------------------------------------------------------------------------- helpers, config


def test_water_speed_from_the_propeller_map(vehicle):
    rpm = vehicle.propeller_rpm_for_speed(1.5)
    assert water_speed_from_rpm(rpm, vehicle.prop_advance_k_m) == pytest.approx(1.5)


def test_body_to_ned():
    v = body_to_ned((1.0, 0.0, 0.0), 0.0, 0.0, math.pi / 2)
    assert np.allclose(v, (0.0, 1.0, 0.0), atol=1e-12)
    v = body_to_ned((1.0, 0.0, 0.0), 0.0, math.radians(30.0), 0.0)  # nose up: climbing
    assert np.allclose(v, (math.cos(math.radians(30)), 0.0, -0.5), atol=1e-12)


def test_navigation_config_defaults_and_errors(tmp_path, nav_cfg):
    assert EkfParams(**nav_cfg.ekf) == EkfParams()  # the code's defaults are the shipped file
    d = DockParams(**nav_cfg.dock)
    for f in dataclasses.fields(DockParams):
        a, b = getattr(d, f.name), getattr(DockParams(), f.name)
        assert a == b or math.isclose(a, b, rel_tol=1e-12), f.name
    assert nav_cfg.max_silence_s == 30.0 and nav_cfg.max_sigma_m == 10.0
    text = DEFAULT_NAVIGATION.read_text()
    cases = {
        "range_gate = 6.63": ("range_gate = -1.0", "lbl.range_gate"),
        "max_silence_s = 30.0": ("max_silence_s = 30.0\nmax_silense_s = 3.0", "health.max_silense_s"),  # unknown
        'mode = "filter"': ('mode = "kalman"', "dock.mode"),
        "max_outliers = 1": ("max_outliers = 1.5", "init.max_outliers"),
        "window_s = 4.0": ("", "init.window_s"),  # missing
        "max_sigma_m = 10.0  ": ("max_sigma_m = 20.0  ", "init.max_sigma_m"),  # above health's: refused
    }
    for old, (new, key) in cases.items():
        assert old in text, old
        p = tmp_path / "nav.toml"
        p.write_text(text.replace(old, new, 1))
        with pytest.raises(ConfigError) as err:
            load_navigation(p)
        assert err.value.key == key and str(p) in str(err.value)
    with pytest.raises(ConfigError):
        load_navigation(tmp_path / "missing.toml")
    with pytest.raises(ValueError):
        EkfParams(range_gate=0.0)
    with pytest.raises(ValueError):
        DockParams(mode="x")


def test_nav_is_pure():
    """autopilot/nav imports numpy, the shared geometry and itself only: no configs, no sitl, no I/O modules."""
    allowed = {"__future__", "math", "collections", "dataclasses", "numpy", "geometry", "autopilot", "typing"}
    for path in (Path(__file__).resolve().parents[1] / "autopilot" / "nav").glob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [node.module or ""]
            else:
                continue
            for n in names:
                assert n.split(".")[0] in allowed, f"{path.name} imports {n}"
                if n.startswith("autopilot"):
                    assert n.startswith("autopilot.nav"), f"{path.name} imports {n}"
@pytest.mark.slow
def test_eigvalsh2_max_is_numpys_bit_for_bit():
    """The EKF's closed form of the 2 x 2 largest eigenvalue (LAPACK's operations) against np.linalg.eigvalsh."""
    from autopilot.nav.ekf import _eigvalsh2_max

    rng = np.random.default_rng(11)
    n = 0
    for k in range(40000):
        s = 10.0 ** rng.uniform(-12, 8)
        mode = k % 5
        if mode == 0:  # covariance-like
            m = rng.normal(size=(2, 2)) * s
            m = m @ m.T
        elif mode == 1:  # nearly diagonal: the split tests
            a, c = rng.uniform(0, 1, 2) * s
            b = rng.normal() * s * 10.0 ** rng.uniform(-19, 0)
            m = np.array([[a, b], [b, c]])
        elif mode == 2:  # indefinite
            m = rng.normal(size=(2, 2)) * s
            m = m + m.T
        elif mode == 3:  # equal diagonal, or diagonal
            a = rng.uniform(-1, 1) * s
            m = np.array([[a, 0.0], [0.0, a * rng.uniform()]]) if k % 2 else np.array([[a, s], [s, a]])
        else:
            m = np.array([[0.0, 0.0], [0.0, 0.0]]) if k % 10 == 4 else np.array([[s, math.nan], [math.nan, s]])
        got = _eigvalsh2_max(float(m[0, 0]), float(m[1, 0]), float(m[1, 1]))
        want = float(np.linalg.eigvalsh(m)[-1])
        assert got == want or (math.isnan(got) and math.isnan(want)), (m, got, want)
        n += 1
    assert n == 40000


def test_ekf_predict_equals_the_block_formula():
    """predict() on floats against the array form of F P F^T + Q and the trapezoid position step, exactly."""
    rng = np.random.default_rng(5)
    p = EkfParams()
    ekf = LblEkf(p)
    a0 = rng.normal(size=(4, 4))
    ekf.P = a0 @ a0.T
    ekf.x = rng.normal(size=4) * 50.0
    ekf.predict(0.0, 0.3, 1.2)
    t, vw = 0.0, ekf.water_velocity
    for k in range(500):
        t_prev = t
        t += (0.02, 0.0, 0.04, 0.013)[k % 4]
        dt = t - t_prev  # as the filter sees it
        h, u = float(rng.uniform(-4, 4)), float(rng.uniform(0, 2))
        x, P = ekf.x.copy(), ekf.P.copy()
        vw_new = u * np.array([math.cos(h), math.sin(h)])
        if dt > 0:
            x[:2] += (0.5 * (vw + vw_new) + x[2:]) * dt
            ppc = P[:2, 2:] + dt * P[2:, 2:]
            P[:2, :2] += dt * (P[:2, 2:] + P[2:, :2]) + dt * dt * P[2:, 2:]
            P[:2, 2:] = ppc
            P[2:, :2] = ppc.T
            qp, qc = p.position_noise_m2_s * dt, p.current_walk_m_s_sqrt_s ** 2 * dt
            P[0, 0] += qp
            P[1, 1] += qp
            P[2, 2] += qc
            P[3, 3] += qc
        ekf.predict(t, h, u)
        vw = vw_new
        assert np.array_equal(ekf.x, x), (k, ekf.x - x)
        assert np.array_equal(ekf.P, P), (k, dt, ekf.P - P)
        assert np.array_equal(ekf.water_velocity, vw)
    ekf.initialised = True
    h = ekf.health(t)
    assert h.position_sigma_m == math.sqrt(float(np.linalg.eigvalsh(ekf.P[:2, :2])[-1]))
    assert h.current_sigma_m_s == math.sqrt(float(np.linalg.eigvalsh(ekf.P[2:, 2:])[-1]))
@pytest.mark.slow
def test_dock_pose_is_the_estimate():
    """DockEstimator.pose (guidance's every-tick view) gives the numbers of estimate(), in both modes, with the
    nodes ordered by id and the docking node last (bit for bit where numpy's 2x2 products are OpenBLAS's fused
    ones, as here: pose's plain floats are what f @ x rounds to then; to 1e-12 elsewhere)."""
    from autopilot.control.sdre_hosmc import numpy_products_as_kernel
    from configs.scenario import load_scenario
    from sitl.dock import DockPlatform

    sc = load_scenario()
    for mode in ("filter", "latest"):
        dock = DockPlatform(sc.dock, np.random.default_rng(43))
        est = DockEstimator(DockParams(**{**load_navigation().dock, "mode": mode}))
        assert est.pose(0.0) is None
        checked = exact = 0
        for k in range(int(600 / 0.1)):
            t = 0.1 * k
            s = dock.update(t, (0.0, 0.0, 8.0))
            _feed_report(est, s.report)
            e, p = est.estimate(t), est.pose(t)
            if e is None:
                assert p is None
                continue
            ids = [i for i in sorted(e.nodes) if i != e.docking_node_id] + [e.docking_node_id]
            close = dict(rtol=1e-12, atol=1e-12)
            assert np.allclose(p.position_ned, e.position_ned, **close)
            assert np.allclose((p.heading_rad, p.heading_rate_rad_s), (e.heading_rad, e.heading_rate_rad_s), **close)
            assert np.allclose(p.rate_ne, e.rate_ned[:2], **close)
            assert p.time_valid_s == e.time_s - e.age_s and p.age_s == e.age_s
            assert np.allclose(p.nodes_ne, np.array([e.nodes[i][:2] for i in ids]), **close)
            exact += p.position_ned == tuple(e.position_ned.tolist()) and p.heading_rad == e.heading_rad
            checked += 1
        assert checked > 5000
        if numpy_products_as_kernel():  # OpenBLAS's fused 2x2 products: the same bits
            assert exact == checked
    # fewer than three nodes, or a docking node that is not among them: no node set for the vector field
    est = DockEstimator()
    est.update_report(1.0, (10.0, 20.0, 8.0), 0.3, 0.5, 0.01, {1: (1.0, 2.0, 8.0), 2: (3.0, 4.0, 8.0)}, 2)
    assert est.pose(2.0).nodes_ne is None
    est.update_report(2.0, (10.0, 20.0, 8.0), 0.3, 0.5, 0.01, {1: (1.0, 2.0, 8.0), 2: (3.0, 4.0, 8.0),
                                                                3: (5.0, 6.0, 8.0)}, 7)
    assert est.pose(3.0).nodes_ne is None


def test_failsafe_inputs_are_the_health_figures():
    ekf = LblEkf()
    assert ekf.failsafe_inputs(0.0) == (False, math.inf, math.inf)
    beacons = [np.array(b) for b in ((0.0, 0.0, 20.0), (200.0, 0.0, 20.0), (0.0, 200.0, 20.0), (200.0, 200.0, 20.0))]
    rng = np.random.default_rng(3)
    p = np.array([50.0, 80.0])
    for k in range(4000):
        t = 0.02 * k
        ekf.predict(t, 0.4, 1.2)
        p = p + 0.02 * 1.2 * np.array([math.cos(0.4), math.sin(0.4)])
        if k % 50 == 0:
            b = beacons[(k // 50) % 4]
            rng_m = float(np.linalg.norm(np.r_[p, 8.0] - b)) + 0.3 * rng.standard_normal()
            ekf.update_range(rng_m, 0.3, b, 8.0, t, t)
        if k % 37 == 0:
            h = ekf.health(t)
            assert ekf.failsafe_inputs(t) == (h.initialised, h.time_since_range_s, h.position_sigma_m)
    assert ekf.initialised and ekf.failsafe_inputs(80.0)[2] < 5.0
    # a position fix counts as a range for the silence (a filter started from a prior is not silent)
    fresh = LblEkf()
    fresh.predict(0.0, 0.0, 1.0)
    assert fresh.update_position((10.0, 20.0), ((25.0, 0.0), (0.0, 25.0)), time_s=0.0)
    assert fresh.failsafe_inputs(3.0)[:2] == (True, 3.0) and fresh.health(3.0).time_since_range_s == math.inf


def _feed_report(est: DockEstimator, report) -> None:
    """A simulated dock report (sitl.dock DockReport, or None) into the estimator, as the tick passes it."""
    if report is not None:
        est.update_report(report.measured_time_s, report.position_ned, report.heading_rad, report.position_sigma_m,
                          report.heading_sigma_rad, report.nodes, report.docking_node_id)
