"""Benchmark: warm-started certified CARE solver vs SciPy on a state-dependent AUV depth model.

    python -m benchmarks.riccati [--json PATH] [--calls N]

Both solvers are timed side by side in the same loop on the same sequence of matrices: the 4-state depth
model whose speed-dependent entries (hydrodynamic 2x2 block and the -U kinematic term) are scaled by a
factor that varies slowly between 0.8 and 1.2, so A changes at every call as in an SDRE controller.
``measure()`` returns the figures as a dict so that other benchmarks can embed them.
"""
from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time

import numpy as np

from autopilot.control.riccati import CareSolver, solve_care_scipy

A_DEPTH = np.array(
    [
        [-0.32793, -0.25793, 0.00759, 0.0],
        [0.26720, -0.88385, -0.06554, 0.0],
        [0.0, 1.0, 0.0, 0.0],
        [1.0, 0.0, -1.6336, 0.0],
    ]
)
B_DEPTH = np.array([[-0.09937], [-0.16143], [0.0], [0.0]])
Q_DEPTH = np.diag([1.0, 1.0, 10.0, 0.1])
R_DEPTH = np.array([[1.0]])

KEYS = ("fast_us_median", "scipy_us_median", "speedup", "max_rel_err", "kernel", "fallbacks", "calls")


def depth_sequence(calls: int, phase: float = 0.0) -> list[np.ndarray]:
    """A matrices with the speed-dependent entries scaled by 1 + 0.2 sin(.) (factor 0.8 .. 1.2)."""
    seq = []
    for i in range(calls):
        s = 1.0 + 0.2 * math.sin(phase + 2.0 * math.pi * i / max(calls, 1))
        a = A_DEPTH.copy()
        a[:2, :2] *= s
        a[3, 2] *= s
        seq.append(a)
    return seq


def measure(calls: int = 2000) -> dict:
    """Median us per call of CareSolver.solve and of solve_care_scipy on the same sequence.

    ``fallbacks`` counts the SciPy fallbacks of the timed solver, including its one cold start (the
    first call of the sequence has no warm start); 1 means every other call took the fast path.
    ``max_rel_err`` = max over the sequence of ||P_fast - P_scipy||_max / ||P_scipy||_max.
    """
    if calls < 1:
        raise ValueError("calls must be >= 1")
    b = B_DEPTH
    # warm-up: imports, caches, branch predictors (separate solver, different phase)
    warm = CareSolver(Q_DEPTH, R_DEPTH)
    for a in depth_sequence(min(calls, 300), phase=1.0):
        warm.solve(a, b)
        solve_care_scipy(a, b, Q_DEPTH, R_DEPTH)

    solver = CareSolver(Q_DEPTH, R_DEPTH)
    seq = depth_sequence(calls)
    clock = time.perf_counter_ns
    fast_ns: list[int] = []
    scipy_ns: list[int] = []
    max_rel_err = 0.0
    for a in seq:
        t0 = clock()
        p_fast, _k = solver.solve(a, b)
        t1 = clock()
        p_ref = solve_care_scipy(a, b, Q_DEPTH, R_DEPTH)
        t2 = clock()
        fast_ns.append(t1 - t0)
        scipy_ns.append(t2 - t1)
        err = float(np.max(np.abs(p_fast - p_ref)) / np.max(np.abs(p_ref)))
        max_rel_err = max(max_rel_err, err)

    fast_us = statistics.median(fast_ns) / 1e3
    scipy_us = statistics.median(scipy_ns) / 1e3
    return {
        "fast_us_median": fast_us,
        "scipy_us_median": scipy_us,
        "speedup": scipy_us / fast_us if fast_us > 0 else math.inf,
        "max_rel_err": max_rel_err,
        "kernel": solver.kernel,
        "fallbacks": solver.fallback_solves,
        "calls": calls,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.riccati", description=__doc__.splitlines()[0])
    parser.add_argument("--json", metavar="PATH", help="also write the results as JSON to PATH")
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
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(res, fh, indent=2)
            fh.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
