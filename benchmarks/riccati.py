"""Benchmark: warm-started certified CARE solver vs SciPy on the SDRE depth system.

    python -m benchmarks.riccati [--json PATH] [--calls N]

Both solvers are timed side by side in the same loop on the same sequence of matrices. The matrices are the
SDC depth model A(x), B(x) of autopilot.control.design_model (the one the SDRE-HOSMC law solves) along a
state trajectory that changes at every call: pitch swinging +-20 deg (sin(theta)/theta restoring and depth
rate), heave and pitch rates (|w|, |q| cross-flow drag), speed 1.2-1.8 m/s; Q and R from configs/control.toml.
The headline figures are for the 4-state system [w, q, theta, z]; `augmented_5_state` repeats them for the
controller's integral-augmented 5-state system. ``measure()`` returns a dict other benchmarks embed.
"""
from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from autopilot.control.design_model import DesignModel, Subsystem
from autopilot.control.riccati import CareSolver, solve_care_scipy
from benchmarks.common import finish
from configs.control import load_control
from configs.vehicle import load_vehicle

KEYS = ("fast_us_median", "scipy_us_median", "speedup", "max_rel_err", "kernel", "fallbacks", "calls")


def depth_sequence(calls: int, augmented: bool = False,
                   phase: float = 0.0) -> tuple[list[tuple], np.ndarray, np.ndarray]:
    """(A(x_k), B(x_k)) along a state trajectory, and the Q, R of the depth law."""
    model = DesignModel(load_vehicle(), Subsystem.DEPTH)
    gains = load_control().depth
    n = model.n + (1 if augmented else 0)
    seq = []
    for i in range(calls):
        s = phase + 2.0 * math.pi * i / max(calls, 1)
        x = np.array([0.15 * math.sin(3 * s), 0.05 * math.sin(5 * s + 1), math.radians(20) * math.sin(s), 10.0])
        a, b = model.sdc(x, 1.5 + 0.3 * math.sin(2 * s + 0.5))
        if augmented:
            a = np.block([[a, np.zeros((4, 1))], [np.eye(1, 4, model.output), np.zeros((1, 1))]])
            b = np.vstack([b, [[0.0]]])
        seq.append((np.ascontiguousarray(a), np.ascontiguousarray(b)))
    q = np.diag(gains.sdre_q[:n])
    return seq, q, np.array([[gains.sdre_r]])


def measure(calls: int = 2000, augmented: bool = False) -> dict:
    """Median us per call of CareSolver.solve and of solve_care_scipy on the same sequence.

    ``fallbacks`` counts the SciPy fallbacks of the timed solver, including its one cold start (the
    first call of the sequence has no warm start); 1 means every other call took the fast path.
    ``max_rel_err`` = max over the sequence of ||P_fast - P_scipy||_max / ||P_scipy||_max.
    """
    if calls < 1:
        raise ValueError("calls must be >= 1")
    # warm-up: imports, caches, branch predictors (separate solver, different phase)
    warm_seq, q, r = depth_sequence(min(calls, 300), augmented, phase=1.0)
    warm = CareSolver(q, r)
    for a, b in warm_seq:
        warm.solve(a, b)
        solve_care_scipy(a, b, q, r)

    seq, q, r = depth_sequence(calls, augmented)
    solver = CareSolver(q, r)
    clock = time.perf_counter_ns
    fast_ns: list[int] = []
    scipy_ns: list[int] = []
    max_rel_err = 0.0
    for a, b in seq:
        t0 = clock()
        p_fast, _k = solver.solve(a, b)
        t1 = clock()
        p_ref = solve_care_scipy(a, b, q, r)
        t2 = clock()
        fast_ns.append(t1 - t0)
        scipy_ns.append(t2 - t1)
        err = float(np.max(np.abs(p_fast - p_ref)) / np.max(np.abs(p_ref)))
        max_rel_err = max(max_rel_err, err)

    fast_us = statistics.median(fast_ns) / 1e3
    scipy_us = statistics.median(scipy_ns) / 1e3
    out = {
        "fast_us_median": fast_us,
        "scipy_us_median": scipy_us,
        "speedup": scipy_us / fast_us if fast_us > 0 else math.inf,
        "max_rel_err": max_rel_err,
        "kernel": solver.kernel,
        "fallbacks": solver.fallback_solves,
        "calls": calls,
        "states": len(q),
    }
    if not augmented:
        out["augmented_5_state"] = measure(calls, augmented=True)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.riccati", description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, metavar="PATH", help="also write the results as JSON to PATH")
    parser.add_argument("--calls", type=int, default=2000, help="calls in the timed sequence (default 2000)")
    args = parser.parse_args(argv)
    if args.calls < 1:
        parser.error("--calls must be >= 1")
    res = measure(args.calls)
    print(f"fast_us_median  {res['fast_us_median']:.2f}")
    print(f"scipy_us_median {res['scipy_us_median']:.2f}")
    print(f"speedup         {res['speedup']:.1f}")
    print(f"max_rel_err     {res['max_rel_err']:.3e}")
    print(f"kernel          {res['kernel']}")
    print(f"fallbacks       {res['fallbacks']}  (of {res['calls']} calls; 1 = the cold start only)")
    aug = res["augmented_5_state"]
    print(f"5-state (integral-augmented, as the law solves it): fast {aug['fast_us_median']:.2f} us, scipy "
          f"{aug['scipy_us_median']:.2f} us, speedup {aug['speedup']:.1f}, max_rel_err {aug['max_rel_err']:.3e}")
    return finish(args.json, res)


if __name__ == "__main__":
    sys.exit(main())
