"""Switching weighted average vector field for docking (paper section V.C, eqs. 20-23, Figs. 5-7).

Pure library: numpy/scipy only, plain parameters in, arrays and dataclasses out, no I/O.

Conventions: positions in metres, x north, y east; a heading psi is measured from north towards east, so
the unit vector of heading psi is (cos psi, sin psi) and psi = atan2(dy, dx) (as the LoS law, eq. 24).

* eq. 20/21:  U(q) = sum_i rho_i ||N_i - q||,   Q(q) = -grad U(q) = sum_i rho_i (N_i - q) / ||N_i - q||.
  Q is a weighted sum of unit vectors towards the nodes.  At a node k the term of node k itself is
  undefined; it is taken as 0 here.  That keeps the direction of steepest descent of U at N_k (the
  minimum-norm subgradient is along the remaining sum when N_k is not the minimum), so a flow line never
  stalls on a node that is not the minimum.
* eq. 22: rho_i(t) blends from the first weight set (drive to the centre valley) to the second
  (dock at the heavy node) once the vehicle has reached the valley.
* eq. 23: the goal is the minimum of U (where Q = 0): the weighted Fermat-Weber point, computed here two
  independent ways (`weiszfeld`, `field_minimum`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from scipy.optimize import minimize

from geometry.angles import wrap_pi

__all__ = [
    "potential",
    "field",
    "weiszfeld",
    "field_minimum",
    "LevelSetGrid",
    "level_set_grid",
    "WeightSchedule",
    "constant_schedule",
    "weights_at",
    "smoothstep",
    "DockingPath",
    "generate_docking_path",
    "decimate",
    "transform_nodes",
]



def _as_nodes_weights(nodes: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = np.asarray(nodes, dtype=float)
    w = np.asarray(weights, dtype=float)
    if n.ndim != 2 or n.shape[1] != 2 or n.shape[0] < 1:
        raise ValueError(f"nodes must have shape (m, 2), got {n.shape}")
    if w.shape != (n.shape[0],):
        raise ValueError(f"weights must have shape ({n.shape[0]},), got {w.shape}")
    if not np.all(w > 0.0):
        raise ValueError("weights must be positive")
    return n, w


def potential(q: np.ndarray, nodes: np.ndarray, weights: np.ndarray) -> np.ndarray | float:
    """U(q) = sum_i rho_i ||N_i - q|| (eq. 20 with the weights of eq. 21). q (2,) -> float, (N, 2) -> (N,)."""
    n, w = _as_nodes_weights(nodes, weights)
    qa = np.asarray(q, dtype=float)
    d = n[None, :, :] - np.atleast_2d(qa)[:, None, :]
    u = np.sqrt((d * d).sum(axis=2)) @ w
    return float(u[0]) if qa.ndim == 1 else u


def field(q: np.ndarray, nodes: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Q(q) = -grad U = sum_i rho_i (N_i - q)/||N_i - q|| (eq. 21); q (2,) -> (2,), (N, 2) -> (N, 2).

    A node's own term is 0 at that node (no NaN)."""
    n, w = _as_nodes_weights(nodes, weights)
    qa = np.asarray(q, dtype=float)
    d = n[None, :, :] - np.atleast_2d(qa)[:, None, :]
    r = np.sqrt((d * d).sum(axis=2))
    with np.errstate(divide="ignore", invalid="ignore"):
        c = np.where(r > 0.0, w[None, :] / np.where(r > 0.0, r, 1.0), 0.0)
    out: np.ndarray = (c[:, :, None] * d).sum(axis=1)
    return np.asarray(out[0]) if qa.ndim == 1 else out


def _vertex_minimum(nx: list[float], ny: list[float], w: list[float]) -> int | None:
    """Index k of the node that is the minimum of U, if one is: ||sum_{i!=k} rho_i u_ki|| <= rho_k
    (nodes coincident with node k add their weight to rho_k)."""
    m = len(nx)
    for k in range(m):
        rx = ry = 0.0
        wk = w[k]
        for i in range(m):
            if i == k:
                continue
            dx, dy = nx[i] - nx[k], ny[i] - ny[k]
            r = math.sqrt(dx * dx + dy * dy)
            if r > 0.0:
                rx += w[i] * dx / r
                ry += w[i] * dy / r
            else:
                wk += w[i]
        if math.sqrt(rx * rx + ry * ry) <= wk:
            return k
    return None


def _weiszfeld_lists(
    nx: list[float], ny: list[float], w: list[float], tol: float, max_iter: int
) -> tuple[float, float]:
    """Weiszfeld iteration on plain floats with the explicit vertex test first and Vardi-Zhang steps."""
    k = _vertex_minimum(nx, ny, w)
    if k is not None:
        return nx[k], ny[k]
    sw = sum(w)
    x = sum(wi * xi for wi, xi in zip(w, nx)) / sw
    y = sum(wi * yi for wi, yi in zip(w, ny)) / sw
    m = len(nx)
    for _ in range(max_iter):
        sx = sy = s = 0.0
        rx = ry = 0.0
        at_node = -1
        for i in range(m):
            dx, dy = nx[i] - x, ny[i] - y
            r = math.sqrt(dx * dx + dy * dy)
            if r <= 1e-12:
                at_node = i
                continue
            c = w[i] / r
            sx += c * nx[i]
            sy += c * ny[i]
            s += c
            rx += c * dx
            ry += c * dy
        tx, ty = sx / s, sy / s
        if at_node >= 0:  # Vardi-Zhang: step off a node that is not the minimum (the vertex test said so)
            rn = math.hypot(rx, ry)
            g = min(1.0, w[at_node] / rn) if rn > 0.0 else 1.0
            tx, ty = (1.0 - g) * tx + g * x, (1.0 - g) * ty + g * y
        step = math.hypot(tx - x, ty - y)
        x, y = tx, ty
        if step <= tol:
            break
    return x, y


def weiszfeld(nodes: np.ndarray, weights: np.ndarray, tol: float = 1e-9, max_iter: int = 100_000) -> np.ndarray:
    """Weighted geometric median (Fermat-Weber point, minimum of U, eq. 23) by Weiszfeld's algorithm.

    The explicit vertex condition ||sum_{i!=k} rho_i u_ki|| <= rho_k is checked first (Weiszfeld converges
    only sublinearly to a vertex minimum); the iteration uses the Vardi-Zhang step if it lands on a node.
    `tol` is the step length (m) at which the iteration stops."""
    n, w = _as_nodes_weights(nodes, weights)
    x, y = _weiszfeld_lists(n[:, 0].tolist(), n[:, 1].tolist(), w.tolist(), tol, max_iter)
    return np.array([x, y])


def field_minimum(nodes: np.ndarray, weights: np.ndarray, grid_n: int = 41) -> np.ndarray:
    """Minimum of U found independently of `weiszfeld`: a coarse grid over the (padded) node bounding box,
    BFGS on U with the analytic gradient -Q from the best grid point, then a comparison with U at every
    node (U is convex, so the minimum is either that smooth stationary point or a node)."""
    n, w = _as_nodes_weights(nodes, weights)
    lo, hi = n.min(axis=0), n.max(axis=0)
    pad = 0.05 * max(float((hi - lo).max()), 1.0)
    gx = np.linspace(lo[0] - pad, hi[0] + pad, grid_n)
    gy = np.linspace(lo[1] - pad, hi[1] + pad, grid_n)
    X, Y = np.meshgrid(gx, gy, indexing="ij")
    pts = np.column_stack([X.ravel(), Y.ravel()])
    x0 = pts[int(np.argmin(potential(pts, n, w)))]
    scale = float((hi - lo).max()) or 1.0

    def fun(z: np.ndarray) -> tuple[float, np.ndarray]:
        q = z * scale
        return float(potential(q, n, w)) / scale, -field(q, n, w)

    res = minimize(fun, x0 / scale, jac=True, method="BFGS", options={"gtol": 1e-12, "maxiter": 500})
    best: np.ndarray = res.x * scale
    u_best = float(potential(best, n, w))
    u_nodes = np.asarray(potential(n, n, w))
    k = int(np.argmin(u_nodes))
    if u_nodes[k] <= u_best + 1e-12 * max(1.0, abs(u_best)):
        return np.array(n[k])
    return best


class LevelSetGrid(NamedTuple):
    """Grids for Fig. 5: X, Y (n_y, n_x) meshgrid, |Q| and U on it."""

    x: np.ndarray
    y: np.ndarray
    q_norm: np.ndarray
    u: np.ndarray


def level_set_grid(
    nodes: np.ndarray, weights: np.ndarray, x_range: tuple[float, float], y_range: tuple[float, float], n: int
) -> LevelSetGrid:
    """|Q| (eq. 21) and U (eq. 20) on an n x n grid over x_range x y_range, for level-set plots (Fig. 5)."""
    xs = np.linspace(x_range[0], x_range[1], n)
    ys = np.linspace(y_range[0], y_range[1], n)
    X, Y = np.meshgrid(xs, ys)
    pts = np.column_stack([X.ravel(), Y.ravel()])
    qn = np.linalg.norm(field(pts, nodes, weights), axis=1).reshape(X.shape)
    u = np.asarray(potential(pts, nodes, weights)).reshape(X.shape)
    return LevelSetGrid(X, Y, qn, u)


# ----------------------------------------------------------------------------------------------------------
# Weight schedule (eq. 22)


@dataclass(frozen=True)
class WeightSchedule:
    """Switched time-varying weights rho_i(t) of eq. 21/22.

    Switching criterion (latched, happens once): the vehicle has reached the centre valley when its distance
    to the minimum of U for the *first* weight set is <= valley_radius_m.  From then on the weights blend
    from `first` to `second` over blend_time_s with a C1 smoothstep (`weights_at`).  valley_radius_m = 0
    disables switching (constant first-set weights; see `constant_schedule`)."""

    first: tuple[float, ...]
    second: tuple[float, ...]
    valley_radius_m: float
    blend_time_s: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "first", tuple(float(v) for v in self.first))
        object.__setattr__(self, "second", tuple(float(v) for v in self.second))
        if len(self.first) != len(self.second) or not self.first:
            raise ValueError("first and second weight sets must have the same, non-zero length")
        if not all(v > 0.0 and math.isfinite(v) for v in self.first + self.second):
            raise ValueError("weights must be positive and finite")
        if not self.valley_radius_m >= 0.0 or not self.blend_time_s >= 0.0:
            raise ValueError("valley_radius_m and blend_time_s must be >= 0")

    @property
    def switching(self) -> bool:
        """False for a schedule that never switches (valley_radius_m == 0)."""
        return self.valley_radius_m > 0.0


def constant_schedule(weights: tuple[float, ...]) -> WeightSchedule:
    """A schedule that never switches: the constant weight set from the start (the paper's Fig. 8 baseline)."""
    return WeightSchedule(tuple(weights), tuple(weights), 0.0, 0.0)


def smoothstep(s: float) -> float:
    """3 s^2 - 2 s^3 clipped to [0, 1]: C1, zero slope at both ends."""
    if s <= 0.0:
        return 0.0
    if s >= 1.0:
        return 1.0
    return s * s * (3.0 - 2.0 * s)


def _blend(schedule: WeightSchedule, t_since_switch_s: float | None) -> float:
    if t_since_switch_s is None:
        return 0.0
    if schedule.blend_time_s <= 0.0:
        return 1.0 if t_since_switch_s >= 0.0 else 0.0
    return smoothstep(t_since_switch_s / schedule.blend_time_s)


def weights_at(schedule: WeightSchedule, t_since_switch_s: float | None) -> np.ndarray:
    """rho(t) of eq. 22: the first set before the switch (None), a smoothstep blend for
    0 <= t < blend_time_s, the second set afterwards."""
    s = _blend(schedule, t_since_switch_s)
    a, b = np.array(schedule.first), np.array(schedule.second)
    rho: np.ndarray = a + s * (b - a)
    return rho


# ----------------------------------------------------------------------------------------------------------
# Trajectory generator


@dataclass(frozen=True)
class DockingPath:
    """A flow line of the switched field as a regularly spaced polyline (spacing speed * step_s; only the
    last segment is shorter: it ends at the closest approach to the docking node).

    headings[k] is the direction of travel on the segment ending at points[k] (headings[0] is the start
    heading); final_heading_err_rad = wrap(headings[-1] - final_heading_rad).  `reached` is about position
    only: check final_heading_err_rad before docking on it.  switch_index is the index of the point where
    the valley criterion first held (None: never switched); valley_xy is the first set's minimum (NaN for a
    schedule that never switches)."""

    points: np.ndarray
    headings: np.ndarray
    times: np.ndarray
    switch_index: int | None
    reached: bool
    final_heading_err_rad: float
    final_dist_m: float
    valley_xy: np.ndarray


def _path_nodes(nodes: np.ndarray, schedule: WeightSchedule, dock_index: int, speed_m_s: float, step_s: float,
                turn_radius_m: float, arrive_radius_m: float,
                capture_radius_m: float) -> tuple[list[float], list[float]]:
    """generate_docking_path's arguments checked (ValueError naming the bad one); the nodes' x and y as floats."""
    if speed_m_s <= 0.0 or step_s <= 0.0 or turn_radius_m <= 0.0 or arrive_radius_m <= 0.0:
        raise ValueError("speed, step, turn radius and arrive radius must be positive")
    if float(capture_radius_m) < 0.0:
        raise ValueError("capture_radius_m must be >= 0")
    nd = np.asarray(nodes, dtype=float)
    if nd.ndim != 2 or nd.shape[1] != 2 or nd.shape[0] != len(schedule.first):
        raise ValueError("nodes must be (m, 2) with m equal to the number of weights")
    nx: list[float] = nd[:, 0].tolist()
    ny: list[float] = nd[:, 1].tolist()
    if not -len(nx) <= dock_index < len(nx):
        raise ValueError(f"dock_index {dock_index} out of range for {len(nx)} nodes")
    return nx, ny


class _FieldSteering:
    """The direction generate_docking_path steers towards at a point: the weighted field Q(q, rho) of eq. 21
    with rho = first + s (second - first) (eq. 22), blended inside the capture circle with a line-of-sight onto
    the dock axis (see generate_docking_path). Plain floats: it runs once per path step."""

    def __init__(self, nx: list[float], ny: list[float], wa: list[float], wd: list[float], dock_x: float,
                 dock_y: float, capture_radius_m: float, final_heading_rad: float) -> None:
        self.nodes = list(zip(nx, ny, wa, wd))
        self.dock_x, self.dock_y = dock_x, dock_y
        self.cap, self.cap2 = capture_radius_m, capture_radius_m * capture_radius_m
        self.final = final_heading_rad
        self.fhx, self.fhy = math.cos(final_heading_rad), math.sin(final_heading_rad)

    def direction(self, x: float, y: float, s: float, armed: bool) -> tuple[float, float]:
        sqrt = math.sqrt
        fx = fy = 0.0
        for node_x, node_y, a, d in self.nodes:
            dx = node_x - x
            dy = node_y - y
            r = sqrt(dx * dx + dy * dy)
            if r > 0.0:
                c = (a + s * d) / r
                fx += c * dx
                fy += c * dy
        cap = self.cap
        if armed and cap > 0.0:
            rx, ry = x - self.dock_x, y - self.dock_y
            d2 = rx * rx + ry * ry
            along = rx * self.fhx + ry * self.fhy
            if d2 < self.cap2 and along < 0.0:  # inside the capture circle, on the entrance side
                beta = smoothstep(1.0 - sqrt(d2) / cap)
                cross = -rx * self.fhy + ry * self.fhx
                psi_axis = self.final - math.atan(cross / max(-0.5 * along, 1e-3))
                fn = math.hypot(fx, fy) or 1.0
                fx = (1.0 - beta) * fx / fn + beta * math.cos(psi_axis)
                fy = (1.0 - beta) * fy / fn + beta * math.sin(psi_axis)
        return fx, fy


def _arrival(x: float, y: float, ux: float, uy: float, ds: float, dock_x: float, dock_y: float,
             arrive_radius_m: float) -> tuple[float, float, float] | None:
    """Where the step from (x, y) along (ux, uy) of length ds comes within arrive_radius_m of the dock: the
    closest point of the segment to the dock (distance along it, x, y), or None."""
    a = (dock_x - x) * ux + (dock_y - y) * uy
    a = 0.0 if a < 0.0 else (ds if a > ds else a)
    cx, cy = x + a * ux, y + a * uy
    if (cx - dock_x) ** 2 + (cy - dock_y) ** 2 <= arrive_radius_m * arrive_radius_m:
        return a, cx, cy
    return None


class _Switch:
    """When generate_docking_path's weights switch: the first set until the valley criterion holds (within
    valley_radius_m of the first set's minimum, latched), then a smoothstep blend to the second (eq. 22), from
    the start when replanning after the switch. `s` is the blend fraction, `armed` whether the dock counts."""

    def __init__(self, schedule: WeightSchedule, nx: list[float], ny: list[float], wa: list[float], step_s: float,
                 t_since_switch_s: float | None) -> None:
        self.switching = schedule.switching
        if self.switching:
            self.vx, self.vy = _weiszfeld_lists(nx, ny, wa, 1e-6, 10_000)
            self.vr2 = schedule.valley_radius_m**2
        else:
            self.vx, self.vy, self.vr2 = math.nan, math.nan, -1.0
        self.blend_t = schedule.blend_time_s
        self.step_s = step_s
        self.index: int | None = None
        self.t_switch = 0.0
        self.armed = not self.switching  # arrival counts only once the docking weights are in play
        self.blending = False
        self.s = 0.0  # blend fraction of eq. 22: rho = first + s (second - first)
        if self.switching and t_since_switch_s is not None:
            self.index, self.t_switch = 0, -float(t_since_switch_s)
            self.armed = self.blending = True

    def update(self, k: int, x: float, y: float) -> None:
        """Step k at (x, y): latch the switch, advance the blend."""
        if self.switching and self.index is None:
            ex, ey = x - self.vx, y - self.vy
            if ex * ex + ey * ey <= self.vr2:  # valley criterion, latched
                self.index = k
                self.t_switch = k * self.step_s
                self.armed = self.blending = True
        if self.blending:
            tau = (k * self.step_s - self.t_switch) / self.blend_t if self.blend_t > 0.0 else 1.0
            self.s = smoothstep(tau)  # the same blend as weights_at
            self.blending = self.s < 1.0


def _fly(xs: list[float], ys: list[float], hs: list[float], sw: _Switch, steer: _FieldSteering, speed_m_s: float,
         step_s: float, turn_radius_m: float, arrive_radius_m: float, n_steps: int) -> tuple[bool, float | None]:
    """The unicycle of generate_docking_path from the last point of xs, ys, hs, appending to them: each step
    turns towards the field's direction by at most speed / turn radius * step and moves speed * step. Returns
    (reached, the shortened last segment's duration or None)."""
    cos, sin, atan2 = math.cos, math.sin, math.atan2
    ds = speed_m_s * step_s
    dpsi_max = ds / turn_radius_m
    near2 = (arrive_radius_m + ds) ** 2
    dock_x, dock_y = steer.dock_x, steer.dock_y
    x, y, h = xs[-1], ys[-1], hs[-1]
    for k in range(n_steps):
        sw.update(k, x, y)
        fx, fy = steer.direction(x, y, sw.s, sw.armed)
        if fx != 0.0 or fy != 0.0:
            e = wrap_pi(atan2(fy, fx) - h)
            if e > dpsi_max:
                e = dpsi_max
            elif e < -dpsi_max:
                e = -dpsi_max
            h = wrap_pi(h + e)
        ux, uy = cos(h), sin(h)
        nxp, nyp = x + ds * ux, y + ds * uy
        if sw.armed:
            ex, ey = nxp - dock_x, nyp - dock_y
            if ex * ex + ey * ey <= near2 and (hit := _arrival(x, y, ux, uy, ds, dock_x, dock_y,
                                                                arrive_radius_m)) is not None:
                if hit[0] > 0.0:  # 0: the current point is already the closest
                    xs.append(hit[1])
                    ys.append(hit[2])
                    hs.append(h)
                    return True, hit[0] / speed_m_s
                return True, None
        x, y = nxp, nyp
        xs.append(x)
        ys.append(y)
        hs.append(h)
    return False, None


def generate_docking_path(
    start_xy: tuple[float, float] | np.ndarray,
    start_heading_rad: float,
    nodes: np.ndarray,
    schedule: WeightSchedule,
    dock_index: int,
    final_heading_rad: float,
    speed_m_s: float,
    step_s: float,
    turn_radius_m: float,
    max_time_s: float,
    arrive_radius_m: float,
    t_since_switch_s: float | None = None,
    capture_radius_m: float = 0.0,
) -> DockingPath:
    """Follow the switched weighted field (eqs. 21-22) from a start pose with a constant-speed unicycle.

    Each step the heading turns towards the direction of Q(q, rho(t)) by at most speed/turn_radius * step_s,
    then the vehicle moves speed * step_s along the new heading.  The weights follow `schedule` in time:
    first set until the valley criterion holds (within valley_radius_m of the first set's minimum, latched),
    then a smoothstep blend to the second set.  The docking node only counts as reached after the switch
    (or at once for a schedule that never switches), so a pass over the dock on the way into the valley,
    pointing the wrong way, is not an arrival.  Stops when a path segment passes within arrive_radius_m of
    nodes[dock_index] (the last point is then the closest point of that segment), or at max_time_s.

    Replanning after the switch: pass the time since the switch as t_since_switch_s, and the new path starts
    switched (switch_index 0) with the blend continuing where it was, instead of latching afresh.

    Final docking orientation: with capture_radius_m > 0, once armed and within that distance of the dock on
    its entrance side, the steering direction blends (smoothstep of the remaining distance) from the field's
    direction to a line-of-sight onto the dock axis (the line through the dock along final_heading_rad) whose
    lookahead is half the distance still to go along the axis: the cross-track error then shrinks as the
    square of that distance and the heading error with it, so the path arrives on the axis, along the required
    heading, even when the node geometry would bring it in at another angle. 0 leaves the flow alone (the
    paper's method)."""
    nx, ny = _path_nodes(nodes, schedule, dock_index, speed_m_s, step_s, turn_radius_m, arrive_radius_m,
                         capture_radius_m)
    wa = list(schedule.first)
    wd = [b - a for a, b in zip(schedule.first, schedule.second)]
    dock_x, dock_y = nx[dock_index], ny[dock_index]
    sw = _Switch(schedule, nx, ny, wa, step_s, t_since_switch_s)
    steer = _FieldSteering(nx, ny, wa, wd, dock_x, dock_y, float(capture_radius_m), final_heading_rad)
    x, y = float(start_xy[0]), float(start_xy[1])
    xs, ys, hs = [x], [y], [wrap_pi(float(start_heading_rad))]
    if not sw.switching and math.hypot(x - dock_x, y - dock_y) <= arrive_radius_m:
        reached, last_dt = True, None
    else:
        reached, last_dt = _fly(xs, ys, hs, sw, steer, speed_m_s, step_s, turn_radius_m, arrive_radius_m,
                                int(math.ceil(max_time_s / step_s)))
    return _as_path(xs, ys, hs, step_s, last_dt, sw, reached, final_heading_rad, (dock_x, dock_y))


def _as_path(xs: list[float], ys: list[float], hs: list[float], step_s: float, last_dt: float | None,
             sw: _Switch, reached: bool, final_heading_rad: float, dock_xy: tuple[float, float]) -> DockingPath:
    """The flown points as a DockingPath: step_s apart in time, the last segment last_dt long when it was cut
    short at the arrival."""
    times = np.arange(len(xs), dtype=float) * step_s
    if last_dt is not None:  # the shortened last segment
        times[-1] = times[-2] + last_dt
    return DockingPath(
        points=np.column_stack([xs, ys]),
        headings=np.array(hs),
        times=times,
        switch_index=sw.index,
        reached=reached,
        final_heading_err_rad=wrap_pi(hs[-1] - final_heading_rad),
        final_dist_m=math.hypot(xs[-1] - dock_xy[0], ys[-1] - dock_xy[1]),
        valley_xy=np.array([sw.vx, sw.vy]),
    )


def decimate(points: np.ndarray, spacing_m: float) -> np.ndarray:
    """Waypoints for a LoS follower: points at least spacing_m apart along the path (arc length), the first
    and the last always kept; a waypoint closer than spacing_m / 2 before the last one is dropped so the
    final leg (which sets the docking approach direction) is not a degenerate stub."""
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError("points must have shape (k, 2)")
    if spacing_m <= 0.0:
        raise ValueError("spacing_m must be positive")
    if len(p) <= 2:
        return p.copy()
    seg = np.hypot(*np.diff(p, axis=0).T)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    keep = [0]
    nxt = spacing_m
    for i in range(1, len(p) - 1):
        if arc[i] >= nxt:
            keep.append(i)
            nxt = arc[i] + spacing_m
    if len(keep) > 1 and arc[-1] - arc[keep[-1]] < 0.5 * spacing_m:
        keep.pop()
    keep.append(len(p) - 1)
    return p[keep]


def transform_nodes(
    nodes: np.ndarray, dx: float, dy: float, dyaw_rad: float, about: tuple[float, float] | np.ndarray | None = None
) -> np.ndarray:
    """Move a node set rigidly: rotate by dyaw_rad (positive from north towards east, so a heading psi
    becomes psi + dyaw_rad) about the point `about` (default: the nodes' centroid), then translate by
    (dx, dy)."""
    n = np.asarray(nodes, dtype=float)
    c = n.mean(axis=0) if about is None else np.asarray(about, dtype=float)
    cs, sn = math.cos(dyaw_rad), math.sin(dyaw_rad)
    rot = np.array([[cs, -sn], [sn, cs]])
    moved: np.ndarray = (n - c) @ rot.T + c + np.array([dx, dy])
    return moved
