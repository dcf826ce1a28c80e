"""A sensor reading that steps where its rate sensor says nothing moved: the AHRS heading against the gyro, the
depth against the DVL's vertical velocity.

A step of the AHRS heading from one 50 Hz sample to the next of 10 deg would be a yaw rate of 500 deg/s (the
NPS AUV turns at some 10 deg/s at full rudder), and a depth step of 0.3 m from one 10 Hz sample to the next a
heave of 3 m/s (it dives at some 0.3 m/s): the reading is wrong, not the vehicle (a magnetic disturbance, a
re-initialised AHRS, a pressure sensor's offset). Each new sample's change is compared with the change its
rate sensor predicts over the interval,

    d_k = (y_k - y_(k-1)) - dt * y_dot(rate)          (heading wrapped to +-pi)

whose noise is the reading's white noise times sqrt(2) (0.7 deg for the heading, 2.8 cm for the depth at the
simulated sensors' 0.5 deg and 2 cm): a turn or a dive that the rate sensor sees leaves d at its noise, and a
reading that drifts, or stops moving, changes by little from one sample to the next, so neither looks like a
step. |d| above the gate opens a suspect step of size d; if the reading comes back (the next d cancels it to
within the gate) it was one wild sample, counted and dropped; if instead `confirm` samples in a row move
within the gate, the reading has stepped and stays there: the step is added to the channel's offset, and the
check's output is the reading less its offset from then on (the same step back clears it). While a step is
suspect the output is the last output carried forward by the rate, so neither the wild sample nor the
unconfirmed step reaches the filters and the laws.

Which side of the step is right cannot be told from the step alone; the check keeps the side that agrees with
the flight so far (the heading the gyro carried, the depth the DVL's heave carried since the surface), which
is right for a sensor that picks up an offset. A bias that grows slowly, or a step below the gate, is not seen
(a second heading or depth sensor would be needed). Pure: state in the object, time and samples as arguments.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from geometry.angles import wrap_pi


@dataclass
class StepCheck:
    """One channel. gate: the largest change from the rate's prediction between two samples taken as noise (in
    the reading's unit; 0 turns the check off); confirm: samples in a row within the gate after a larger change
    that make it a step; max_gap_s: a longer gap between samples (or no rate) restarts the check from the
    reading; angle: wrap differences to +-pi."""

    gate: float
    confirm: int
    max_gap_s: float
    angle: bool = False
    offset: float = 0.0  # added up steps: output = reading - offset
    steps: int = 0
    outliers: int = 0
    _t: float | None = None
    _prev: float = 0.0  # the last reading
    _out: float = 0.0  # the last output
    _pending: float = 0.0  # the suspect step (0: none)
    _held: int = 0  # samples within the gate since the suspect step

    def _diff(self, a: float) -> float:
        return wrap_pi(a) if self.angle else a

    def _less_offset(self, reading: float) -> float:
        """The reading less the offset (the reading's own bits when there is none)."""
        return reading if self.offset == 0.0 else self._diff(reading - self.offset)

    def update(self, t: float, reading: float, rate: float | None) -> tuple[float, float | None]:
        """One new sample at t and its rate sensor's rate (None: no rate); returns the output and, when this
        sample confirmed a step, its size (else None)."""
        dt = 0.0 if self._t is None else t - self._t
        restart = self._t is None or rate is None or not 0.0 < dt <= self.max_gap_s or self.gate <= 0.0
        if restart or not math.isfinite(reading):
            self._t, self._pending, self._held = t, 0.0, 0
            if math.isfinite(reading):
                self._prev = reading
                self._out = self._less_offset(reading)
            return self._out, None
        assert rate is not None  # restart above when it is None
        d = self._diff(reading - self._prev - dt * rate)
        carried = self._diff(self._out + dt * rate)
        self._t, self._prev = t, reading
        step = None
        if self._pending == 0.0:
            if abs(d) > self.gate:
                self._pending, self._held = d, 0
        elif abs(self._diff(d + self._pending)) <= self.gate:  # it came back: one wild sample (or a few)
            self.outliers += 1
            self._pending = 0.0
        elif abs(d) <= self.gate:
            self._held += 1
            if self._held >= self.confirm:
                step, self._pending = self._pending, 0.0
                self.offset = self._diff(self.offset + step)
                self.steps += 1
        else:  # another jump while one is suspect: the two together
            self._pending, self._held = self._diff(self._pending + d), 0
        self._out = carried if self._pending != 0.0 else self._less_offset(reading)
        return self._out, step
