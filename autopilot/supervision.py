"""Fin supervision and failsafes, pure: the loop feeds status frames and health figures, these decide."""
from __future__ import annotations

import math
from dataclasses import dataclass, field


@dataclass
class FinSupervisor:
    """Fin fault when no FIN_STATUS arrives for status_timeout_s, or a measured fin stays more than mismatch_rad
    from its command for mismatch_s (allowing for the lag and rate limit of the servos)."""

    status_timeout_s: float
    mismatch_rad: float
    mismatch_s: float
    last_status_t: float | None = None
    mismatch_since: float | None = None
    fault: str | None = None

    def on_status(self, t_s: float, measured: tuple[float, float, float, float], commanded: tuple[float, ...],
                  node_faults: int) -> None:
        self.last_status_t = t_s
        worst = max(abs(m - c) for m, c in zip(measured, commanded))
        if worst > self.mismatch_rad:
            if self.mismatch_since is None:
                self.mismatch_since = t_s
            elif t_s - self.mismatch_since >= self.mismatch_s and self.fault is None:
                self.fault = f"fin position mismatch {math.degrees(worst):.1f} deg for {self.mismatch_s:.1f} s"
        else:
            self.mismatch_since = None

    def check(self, t_s: float, started_s: float) -> str | None:
        if self.fault is None:
            ref = self.last_status_t if self.last_status_t is not None else started_s
            if t_s - ref > self.status_timeout_s:
                self.fault = f"no FIN_STATUS for {t_s - ref:.2f} s (CAN or fin node silent)"
        return self.fault


@dataclass
class Failsafes:
    """Latching failsafe conditions with their configured actions."""

    nav_silence_s: float
    nav_sigma_m: float
    max_depth_m: float
    actions: dict[str, str]
    active: dict[str, str] = field(default_factory=dict)  # name -> reason

    def evaluate(self, *, nav_initialised: bool, since_range_s: float, nav_sigma_m: float, depth_m: float | None,
                 fin_fault: str | None) -> list[tuple[str, str, str]]:
        """New failsafes as (name, action, reason)."""
        new: list[tuple[str, str, str]] = []

        def trip(name: str, reason: str) -> None:
            if name not in self.active:
                self.active[name] = reason
                new.append((name, self.actions[name], reason))

        if nav_initialised and since_range_s > self.nav_silence_s:
            trip("nav", f"navigation lost: no accepted LBL range for {since_range_s:.0f} s")
        elif nav_initialised and nav_sigma_m > self.nav_sigma_m:
            trip("nav", f"navigation lost: position sigma {nav_sigma_m:.1f} m")
        if fin_fault is not None:
            trip("fin", f"fin fault: {fin_fault}")
        if depth_m is not None and depth_m > self.max_depth_m:
            trip("depth", f"depth limit: {depth_m:.1f} m > {self.max_depth_m:.1f} m")
        return new
