"""Cost of one physics step of the 6-DOF NPS AUV model: the C kernel (sitl.vehicle._sixdof) and the Python
reference RK4, measured side by side in one run, and the physics real-time factor at dt = 0.02 s.

    python -m benchmarks.physics [--json out/physics.json] [--steps 20000]

physics_rtf = simulated seconds per wall second of the stepping loop alone (SixDofModel.step, i.e. the C
kernel when it is built, with the public API's per-call overhead; sensors and control are not included).
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

from benchmarks.common import finish
from configs.vehicle import load_vehicle
from sitl.vehicle.dynamics import Environment, SixDofModel, kernel_available

DT_S = 0.02


def _commands(model: SixDofModel, n: int) -> list[np.ndarray]:
    """Time-varying fin and propeller commands (a slow weave, occasionally beyond the fin limits)."""
    lim = model.actuators.limit[0]
    out = []
    for k in range(n):
        t = k * DT_S
        out.append(np.array([1.3 * lim * math.sin(0.2 * t), 0.5 * lim * math.sin(0.13 * t), 0.1 * math.cos(0.3 * t),
                             -0.1 * math.cos(0.3 * t), 1200.0 + 200.0 * math.sin(0.05 * t)]))
    return out


def _loop(step, x0: np.ndarray, cmds: list[np.ndarray], env: Environment) -> tuple[float, np.ndarray]:
    x = x0
    t0 = time.perf_counter()
    for u in cmds:
        x = step(x, u, env, DT_S)
    return time.perf_counter() - t0, x


def _best_us(step, x0, cmds, env, repeats: int) -> tuple[float, np.ndarray]:
    best, x = math.inf, x0
    for _ in range(repeats):
        wall, x = _loop(step, x0, cmds, env)
        best = min(best, wall)
    return best / len(cmds) * 1e6, x


def measure(steps: int = 20000, python_steps: int | None = None, repeats: int = 3) -> dict:
    """Microseconds per RK4 step of the C kernel and of the Python path (best of `repeats` loops of
    `steps` resp. `python_steps` steps over the same trajectory), their ratio and the physics RTF at 0.02 s."""
    if steps < 1:
        raise ValueError("steps must be >= 1")
    python_steps = python_steps if python_steps is not None else max(200, steps // 40)
    model = SixDofModel(load_vehicle())
    env = Environment(np.array([0.1, -0.2, 0.0]), np.zeros(6))
    x0 = model.trim_state(1.5, depth_m=20.0)
    result: dict = {
        "dt_s": DT_S,
        "kernel_available": kernel_available(),
        "kernel": model.kernel,
        "steps_c": 0,
        "steps_python": python_steps,
        "us_per_step_c": None,
        "us_per_step_python": None,
        "python_over_c": None,
        "physics_rtf": None,
        "physics_rtf_c": None,
        "physics_rtf_python": None,
        "max_abs_diff_c_python": None,
    }
    cmds_py = _commands(model, python_steps)
    us_py, x_py = _best_us(model.step_python, x0, cmds_py, env, repeats)
    result["us_per_step_python"] = us_py
    result["physics_rtf_python"] = DT_S / (us_py * 1e-6)
    if model.kernel == "c":
        cmds = _commands(model, steps)
        us_c, _ = _best_us(model.step, x0, cmds, env, repeats)
        _, x_c = _loop(model.step, x0, cmds_py, env)  # same trajectory as the Python loop
        result.update(
            steps_c=steps,
            us_per_step_c=us_c,
            python_over_c=us_py / us_c,
            physics_rtf_c=DT_S / (us_c * 1e-6),
            max_abs_diff_c_python=float(np.abs(x_c - x_py).max()),
        )
    result["physics_rtf"] = result["physics_rtf_c"] if model.kernel == "c" else result["physics_rtf_python"]
    return result


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", type=Path, help="write the figures here")
    ap.add_argument("--steps", type=int, default=20000, help="steps per timed loop of the C kernel")
    args = ap.parse_args(argv)
    r = measure(steps=args.steps)
    if r["us_per_step_c"] is not None:
        print(f"physics step  C {r['us_per_step_c']:7.2f} us   python {r['us_per_step_python']:7.1f} us   "
              f"python/C {r['python_over_c']:6.1f}x   (C {r['steps_c']} steps, python {r['steps_python']} steps)")
        print(f"C vs python after {r['steps_python']} steps: max |dx| = {r['max_abs_diff_c_python']:.2e}")
    else:
        why = "disabled by AUV_SIXDOF_NO_KERNEL" if r["kernel_available"] else "not built"
        print(f"physics step  C ({why})   python {r['us_per_step_python']:7.1f} us")
    print(f"physics_rtf {r['physics_rtf']:.0f} at dt = {r['dt_s']} s  (kernel: {r['kernel']}; "
          f"python path alone {r['physics_rtf_python']:.0f})")
    return finish(args.json, r)


if __name__ == "__main__":
    sys.exit(main())
