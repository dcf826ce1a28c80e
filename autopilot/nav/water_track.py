"""The current measured by the DVL itself: its bottom track is the velocity over ground, its water track the
velocity through the water (against a layer a few metres out), so their difference in NED is the current,
c = R (v_bottom - v_water), with no model of the hull in it. The filter's current (autopilot.nav.ekf) comes
from the propeller map's speed through the water instead, which misses the fin and cross-flow drag of a slow,
turning hull and the propeller's asymmetry astern: in GUIDED's braking and holding it was 0.1-1 m/s off.
Pure: samples and times in, a low-passed estimate out."""
from __future__ import annotations

import math

import numpy as np

from autopilot.nav.ekf import body_to_ned


class WaterTrackCurrent:
    """First-order low-pass (time constant `tc_s`) of c = R (v_bottom - v_water) over the samples that carry
    both tracks; `current(t)` is None without a sample in the last `max_age_s`; `speed(t, default)` is the last
    water-track speed along the hull, else the default."""

    def __init__(self, tc_s: float, max_age_s: float) -> None:
        self.tc_s, self.max_age_s = tc_s, max_age_s
        self._c: np.ndarray | None = None
        self._t: float | None = None
        self._u = math.nan  # the last sample's speed through the water along the hull
        self.samples = 0

    def update(self, t_s: float, bottom_body: tuple[float, float, float], water_body: tuple[float, float, float],
               roll_rad: float, pitch_rad: float, yaw_rad: float) -> None:
        """One DVL sample with both tracks (body axes, m/s) and the attitude at it."""
        diff = np.asarray(bottom_body, dtype=float) - np.asarray(water_body, dtype=float)
        c = body_to_ned(diff, roll_rad, pitch_rad, yaw_rad)[:2]
        if self._c is None or self._t is None:
            self._c = c
        else:
            a = min(1.0, max(0.0, t_s - self._t) / self.tc_s) if self.tc_s > 0.0 else 1.0
            self._c = self._c + a * (c - self._c)
        self._t = t_s
        self._u = float(water_body[0])
        self.samples += 1

    def current(self, t_s: float) -> np.ndarray | None:
        """The low-passed current (north, east m/s), or None when the water track has been silent too long."""
        if self._c is None or self._t is None or t_s - self._t > self.max_age_s or not math.isfinite(t_s):
            return None
        return self._c.copy()

    def speed(self, t_s: float, default: float) -> float:
        """The last water-track sample's speed through the water along the hull (m/s), or `default` (the
        caller's other measure of it) when the water track has been silent too long."""
        if self._t is None or t_s - self._t > self.max_age_s or not math.isfinite(t_s):
            return default
        return self._u
