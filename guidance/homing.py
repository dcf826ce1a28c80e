"""Grid potential-field homing planner (paper section V.B, after Khatib [22]) made local-minimum free.

The paper breaks the free space into a fine grid, gives the goal an attractive and obstacles a repulsive
potential, and lets the vehicle descend the field.  A plain Khatib field (attractive 0.5 k_att d^2 plus
repulsive 0.5 k_rep (1/rho - 1/rho0)^2) has local minima between obstacles, so the path is searched on the
NF1 navigation function of Barraquand & Latombe instead: a Dijkstra wavefront from the goal over the free
cells of the inflated occupancy grid, whose step costs are scaled by (1 + w * normalised repulsive
potential) so the wavefront, and the path, keep away from obstacles.  Steepest descent on NF1 from the
start cell decreases strictly at every step, so it can neither stall nor loop.  The cell path is then
string-pulled into a few straight legs (for line-of-sight guidance), each accepted only if its *exact*
clearance to the original obstacles is at least the safety radius, so the guarantee does not depend on
the grid.

Coordinates are (x north, y east) in metres.  Grid arrays have shape (ny, nx): row j is y_centres[j],
column i is x_centres[i].  The obstacles and their exact distances are the shared ones of `geometry.planar`.
Pure library: numpy, scipy and geometry only, no I/O.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np
from scipy import ndimage, sparse
from scipy.sparse import csgraph

from geometry.angles import wrap_pi
from geometry.planar import Circle, Obstacle, distance_to_obstacle, finite_pair, points_clearance, segments_clearance

__all__ = [
    "Workspace",
    "PotentialParams",
    "HomingPlan",
    "navigation_function",
    "plan_home",
    "turn_arc",
    "plan_home_from_pose",
]

_MAX_CELLS = 4_000_000  # grid size guard (memory of the graph: ~8 edges per cell)


# ------------------------------------------------------------------------------------ workspace, params


@dataclass(frozen=True)
class Workspace:
    """Rectangular planning area [x_min, x_max] x [y_min, y_max] (m) tiled by square cells of resolution_m.

    The grid has nx = floor((x_max - x_min) / resolution_m) columns (likewise ny rows), so every cell
    centre lies inside the area; a remainder strip narrower than one cell at the max edges is not gridded.
    """

    x_min: float
    x_max: float
    y_min: float
    y_max: float
    resolution_m: float

    def __post_init__(self) -> None:
        vals = [float(getattr(self, k)) for k in ("x_min", "x_max", "y_min", "y_max", "resolution_m")]
        if not all(math.isfinite(v) for v in vals):
            raise ValueError(f"Workspace bounds and resolution must be finite, got {vals}")
        x0, x1, y0, y1, res = vals
        if not (x1 > x0 and y1 > y0):
            raise ValueError(f"Workspace needs x_min < x_max and y_min < y_max, got {vals[:4]}")
        if not res > 0.0:
            raise ValueError(f"Workspace.resolution_m must be > 0, got {res}")
        if res > min(x1 - x0, y1 - y0):
            raise ValueError(f"Workspace.resolution_m {res} exceeds the workspace extent")
        for k, v in zip(("x_min", "x_max", "y_min", "y_max", "resolution_m"), vals):
            object.__setattr__(self, k, v)
        if self.nx * self.ny > _MAX_CELLS:
            raise ValueError(f"Workspace grid of {self.nx} x {self.ny} cells exceeds {_MAX_CELLS}; coarsen it")

    @property
    def nx(self) -> int:
        return max(1, int(math.floor((self.x_max - self.x_min) / self.resolution_m + 1e-9)))

    @property
    def ny(self) -> int:
        return max(1, int(math.floor((self.y_max - self.y_min) / self.resolution_m + 1e-9)))

    def centres(self) -> tuple[np.ndarray, np.ndarray]:
        """Cell-centre coordinates (x_centres (nx,), y_centres (ny,))."""
        r = self.resolution_m
        return self.x_min + (np.arange(self.nx) + 0.5) * r, self.y_min + (np.arange(self.ny) + 0.5) * r

    def contains(self, p: Sequence[float]) -> bool:
        return self.x_min <= p[0] <= self.x_max and self.y_min <= p[1] <= self.y_max


@dataclass(frozen=True)
class PotentialParams:
    """Potential-field gains (paper V.B, Khatib [22]).

    Attractive U_att = 0.5 k_att d_goal^2 (pure quadratic; NF1 replaces it for the search, it is kept for
    plotting).  Repulsive U_rep = 0.5 k_rep (1/rho - 1/rho0)^2 for rho < rho0 = influence_m, else 0, with
    rho the distance to the nearest inflated (occupied) cell.  The wavefront step cost is multiplied by
    1 + repulsive_weight * U_rep / U_rep(rho = one cell), the normalised repulsion in [0, 1]; because of the
    normalisation k_rep scales the exposed potential only, the path depends on influence_m and
    repulsive_weight.
    """

    k_att: float = 1.0
    k_rep: float = 100.0
    influence_m: float = 40.0
    repulsive_weight: float = 2.0

    def __post_init__(self) -> None:
        for k in ("k_att", "k_rep", "influence_m", "repulsive_weight"):
            v = float(getattr(self, k))
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"PotentialParams.{k} must be finite and >= 0, got {getattr(self, k)!r}")
            object.__setattr__(self, k, v)
        if self.influence_m <= 0.0:
            raise ValueError(f"PotentialParams.influence_m must be > 0, got {self.influence_m}")


# -------------------------------------------------------------------------------------------- the grid


@dataclass(frozen=True)
class _Grid:
    ws: Workspace
    xc: np.ndarray  # (nx,)
    yc: np.ndarray  # (ny,)
    free: np.ndarray  # (ny, nx) bool
    u_rep_norm: np.ndarray  # (ny, nx) in [0, 1], 0 on occupied cells
    u_rep: np.ndarray  # (ny, nx), inf on occupied cells


def _build_grid(obstacles: Sequence[Obstacle], ws: Workspace, safety_radius_m: float, params: PotentialParams) -> _Grid:
    xc, yc = ws.centres()
    res = ws.resolution_m
    X, Y = np.meshgrid(xc, yc)  # (ny, nx)
    # Conservative: a cell is occupied if its centre is within safety + half a cell diagonal of an obstacle,
    # so every point of a free cell, and every grid step between free cells, has clearance > safety.
    thresh = safety_radius_m + 0.5 * math.sqrt(2.0) * res
    free = np.ones(X.shape, dtype=bool)
    for ob in obstacles:  # exact distances, only inside the obstacle's bounding box grown by the threshold
        v = np.asarray(ob.center)[None] if isinstance(ob, Circle) else ob.array
        grow = thresh + (ob.radius_m if isinstance(ob, Circle) else 0.0)
        i0, i1 = np.searchsorted(xc, v[:, 0].min() - grow), np.searchsorted(xc, v[:, 0].max() + grow, "right")
        j0, j1 = np.searchsorted(yc, v[:, 1].min() - grow), np.searchsorted(yc, v[:, 1].max() + grow, "right")
        if i1 <= i0 or j1 <= j0:
            continue
        sub = np.column_stack([X[j0:j1, i0:i1].ravel(), Y[j0:j1, i0:i1].ravel()])
        d = distance_to_obstacle(sub, ob).reshape(j1 - j0, i1 - i0)
        free[j0:j1, i0:i1] &= d > thresh
    if free.all():
        rho = np.full(X.shape, np.inf)
    else:
        rho = ndimage.distance_transform_edt(free, sampling=res)  # centre-to-centre metres to nearest occupied
    rho0 = params.influence_m
    with np.errstate(divide="ignore"):
        u = np.where(rho < rho0, 0.5 * params.k_rep * (1.0 / rho - 1.0 / rho0) ** 2, 0.0)
    u = np.where(free, u, np.inf)
    shape = (1.0 / res - 1.0 / rho0) ** 2 if rho0 > res else 0.0  # U_rep/k_rep at rho = one cell, the max
    with np.errstate(divide="ignore", invalid="ignore"):
        un = np.where(rho < rho0, (1.0 / rho - 1.0 / rho0) ** 2 / shape, 0.0) if shape > 0 else np.zeros(X.shape)
    un = np.where(free, np.clip(un, 0.0, 1.0), 0.0)
    return _Grid(ws, xc, yc, free, un, u)


def _snap(p: tuple[float, float], g: _Grid, obstacles: Sequence[Obstacle],
          what: str) -> tuple[tuple[int, int] | None, str]:
    """Grid cell (row j, col i) for point p, or None and the reason.  A point in a free cell uses it; else
    the nearest free cell among the 3 x 3 block around p's cell is used (snap within one cell)."""
    ws, res = g.ws, g.ws.resolution_m
    if obstacles and float(min(distance_to_obstacle(np.array([p]), ob)[0] for ob in obstacles)) <= 0.0:
        return None, f"{what} {p} is inside an obstacle"
    i = int(math.floor((p[0] - ws.x_min) / res))
    j = int(math.floor((p[1] - ws.y_min) / res))
    ny, nx = g.free.shape
    if 0 <= i < nx and 0 <= j < ny and g.free[j, i]:
        return (j, i), ""
    best, best_d = None, np.inf
    for dj in (-1, 0, 1):
        for di in (-1, 0, 1):
            jj, ii = j + dj, i + di
            if 0 <= ii < nx and 0 <= jj < ny and g.free[jj, ii]:
                d = math.hypot(g.xc[ii] - p[0], g.yc[jj] - p[1])
                if d < best_d:
                    best, best_d = (jj, ii), d
    if best is not None:
        return best, f"{what} snapped {best_d:.2f} m to the nearest free cell"
    if not ws.contains(p) and not (-1 <= i <= nx and -1 <= j <= ny):
        return None, f"{what} {p} is outside the workspace by more than one cell"
    return None, (
        f"{what} {p} lies in an obstacle inflated by the safety radius (or off the grid) with no free cell "
        f"within one cell"
    )


_OFFSETS = ((0, 1), (1, 0), (1, 1), (1, -1))  # (d_row, d_col): half of the 8-neighbourhood, graph is undirected


def _nf1(g: _Grid, goal: tuple[int, int], repulsive_weight: float) -> np.ndarray:
    """Weighted NF1: Dijkstra distance (m, cost-weighted) from the goal cell over free cells; inf elsewhere."""
    ny, nx = g.free.shape
    res = g.ws.resolution_m
    idx = np.arange(ny * nx).reshape(ny, nx)
    fac = 1.0 + repulsive_weight * g.u_rep_norm
    rows, cols, wts = [], [], []
    for dr, dc in _OFFSETS:
        r0, r1 = 0, ny - dr
        c0, c1 = max(0, -dc), nx - max(0, dc)
        a = (slice(r0, r1), slice(c0, c1))
        b = (slice(r0 + dr, r1 + dr), slice(c0 + dc, c1 + dc))
        ok = g.free[a] & g.free[b]
        step = res * math.hypot(dr, dc)
        rows.append(idx[a][ok])
        cols.append(idx[b][ok])
        wts.append(step * 0.5 * (fac[a][ok] + fac[b][ok]))
    n = ny * nx
    m = sparse.csr_matrix((np.concatenate(wts), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))
    d: np.ndarray = csgraph.dijkstra(m, directed=False, indices=goal[0] * nx + goal[1])
    return d.reshape(ny, nx)


def navigation_function(
    goal_xy: Sequence[float],
    obstacles: Sequence[Obstacle],
    workspace: Workspace,
    safety_radius_m: float,
    params: PotentialParams,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The weighted NF1 navigation function and the Khatib potential on the grid (for plots, Fig. 4).

    Returns (nf1 (ny, nx): cost-weighted wavefront distance to the goal cell in m, inf on occupied or
    unreachable cells; potential (ny, nx): U_att + U_rep, inf on occupied cells; x_centres (nx,);
    y_centres (ny,)).  Raises ValueError if the goal cannot be placed on a free cell (see plan_home).
    """
    goal = finite_pair(goal_xy, "goal_xy")
    _check_safety(safety_radius_m)
    g = _build_grid(tuple(obstacles), workspace, float(safety_radius_m), params)
    cell, why = _snap(goal, g, tuple(obstacles), "goal")
    if cell is None:
        raise ValueError(why)
    nf1 = _nf1(g, cell, params.repulsive_weight)
    X, Y = np.meshgrid(g.xc, g.yc)
    pot = 0.5 * params.k_att * ((X - goal[0]) ** 2 + (Y - goal[1]) ** 2) + g.u_rep
    return nf1, pot, g.xc, g.yc


def _check_safety(s: float) -> None:
    if not (math.isfinite(float(s)) and float(s) >= 0.0):
        raise ValueError(f"safety_radius_m must be finite and >= 0, got {s!r}")


# ------------------------------------------------------------------------------------------- planning


@dataclass(frozen=True, eq=False)
class HomingPlan:
    """Result of plan_home.  waypoints (k, 2) run from the exact start to the exact goal ((0, 2) if not
    found); min_clearance_m is the exact minimum distance of those legs to the original obstacles (inf
    with no obstacles, nan if not found); grid_path_xy (m, 2) are the centres of the NF1 descent cells."""

    found: bool
    waypoints: np.ndarray = field(repr=False)
    reason: str
    min_clearance_m: float
    cells_expanded: int
    grid_path_cells: int
    grid_path_xy: np.ndarray = field(repr=False, default_factory=lambda: np.zeros((0, 2)))
    # False: plan_home_from_pose found no first turn from the pose that keeps the safety radius, and this is the
    # plain plan from the start point (whose first leg may ask for a turn the vehicle cannot make there)
    turn_feasible: bool = True

    @property
    def length_m(self) -> float:
        """Length of the smoothed path (m); nan if not found."""
        if not self.found:
            return math.nan
        return float(np.sum(np.hypot(*np.diff(self.waypoints, axis=0).T))) if len(self.waypoints) > 1 else 0.0


def _ro(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def _fail(reason: str, expanded: int = 0) -> HomingPlan:
    return HomingPlan(False, _ro(np.zeros((0, 2))), reason, math.nan, int(expanded), 0, _ro(np.zeros((0, 2))))


def _descend(nf1: np.ndarray, start: tuple[int, int]) -> list[tuple[int, int]]:
    """Steepest descent on NF1: step to the 8-neighbour of lowest value; strictly decreasing to 0."""
    ny, nx = nf1.shape
    pad = np.full((ny + 2, nx + 2), np.inf)
    pad[1:-1, 1:-1] = nf1
    nb = np.array([(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)])
    path = [start]
    j, i = start
    for _ in range(ny * nx):
        v = nf1[j, i]
        if v == 0.0:
            return path
        vals = pad[j + 1 + nb[:, 0], i + 1 + nb[:, 1]]
        k = int(np.argmin(vals))
        if not vals[k] < v:  # cannot happen for Dijkstra distances with positive steps
            raise RuntimeError("NF1 descent stalled")  # pragma: no cover
        j, i = j + int(nb[k, 0]), i + int(nb[k, 1])
        path.append((j, i))
    raise RuntimeError("NF1 descent did not terminate")  # pragma: no cover


def _string_pull(pts: np.ndarray, obstacles: Sequence[Obstacle], safety: float) -> np.ndarray:
    """Greedy shortcutting: from each anchor jump to the farthest later point whose straight leg has exact
    clearance >= safety (and > 0); the next point if none does (consecutive grid steps are safe by the
    conservative inflation; only a snapped start or goal in the margin can make such a leg closer)."""
    keep = [0]
    i, n = 0, len(pts)
    while i < n - 1:
        cand = np.arange(i + 1, n)
        if obstacles:
            clr = segments_clearance(np.repeat(pts[i][None], len(cand), axis=0), pts[cand], obstacles)
            ok = np.nonzero((clr >= safety) & (clr > 0.0))[0]  # > 0: never touch, even with safety 0
            j = int(cand[ok[-1]]) if len(ok) else i + 1
        else:
            j = n - 1
        keep.append(j)
        i = j
    return pts[keep]


def plan_home(
    start_xy: Sequence[float],
    goal_xy: Sequence[float],
    obstacles: Sequence[Obstacle],
    workspace: Workspace,
    safety_radius_m: float,
    params: PotentialParams,
) -> HomingPlan:
    """Plan a homing path (paper V.B): inflated occupancy grid, Khatib-weighted NF1 wavefront from the goal
    (one Dijkstra), steepest descent from the start, exact-clearance string pulling into straight legs.

    Never raises for an infeasible problem: a start or goal inside an obstacle, outside the workspace or in
    the inflated margin with no free cell within one cell, or a start not connected to the goal, returns
    found=False with the reason.
    """
    start = finite_pair(start_xy, "start_xy")
    goal = finite_pair(goal_xy, "goal_xy")
    _check_safety(safety_radius_m)
    plan, _ = _plan_home(start, goal, tuple(obstacles), workspace, float(safety_radius_m), params)
    return plan


@dataclass(frozen=True)
class _Field:
    """The inflated grid and the NF1 wavefront from the goal's cell: built once, descended from any start."""

    grid: _Grid
    nf1: np.ndarray


def _plan_home(start: tuple[float, float], goal: tuple[float, float], obstacles: tuple[Obstacle, ...],
               workspace: Workspace, safety: float, params: PotentialParams) -> tuple[HomingPlan, _Field | None]:
    """plan_home on checked arguments, and its field (None when the goal has no free cell)."""
    g = _build_grid(obstacles, workspace, safety, params)
    notes = []
    gcell, why = _snap(goal, g, obstacles, "goal")
    if gcell is None:
        return _fail(why), None
    if why:
        notes.append(why)
    nf1 = _nf1(g, gcell, params.repulsive_weight)
    field_ = _Field(g, nf1)
    scell, why = _snap(start, g, obstacles, "start")
    if scell is None:
        return _fail(why), field_
    if why:
        notes.append(why)
    expanded = int(np.count_nonzero(np.isfinite(nf1)))
    if not np.isfinite(nf1[scell]):
        return _fail(
            f"goal unreachable: the start cell is not connected to the goal cell (the goal's free region has "
            f"{expanded} cells; obstacles inflated by {safety:g} m close every gap)",
            expanded,
        ), field_
    wps, cells, centres = _descent(field_, scell, start, goal, obstacles, safety)
    if obstacles:
        if len(wps) > 1:
            clr = float(segments_clearance(wps[:-1], wps[1:], obstacles).min())
        else:
            clr = float(min(distance_to_obstacle(wps, ob)[0] for ob in obstacles))
    else:
        clr = math.inf
    reason = "path found" + (f" ({'; '.join(notes)})" if notes else "")
    if clr < safety:
        reason += f"; minimum clearance {clr:.2f} m is below the safety radius (start or goal in the margin)"
    return HomingPlan(True, _ro(wps), reason, clr, expanded, cells, _ro(centres)), field_


def _descent(f: _Field, cell: tuple[int, int], start: tuple[float, float], goal: tuple[float, float],
             obstacles: tuple[Obstacle, ...], safety: float) -> tuple[np.ndarray, int, np.ndarray]:
    """Steepest descent on NF1 from a start's cell, string-pulled: (waypoints, cells descended, cell centres)."""
    g = f.grid
    cells = _descend(f.nf1, cell)
    centres = np.array([(g.xc[i], g.yc[j]) for j, i in cells])
    pts = np.vstack([np.array(start)[None], centres, np.array(goal)[None]])
    keep = np.ones(len(pts), bool)
    keep[1:] = np.any(np.diff(pts, axis=0) != 0.0, axis=1)  # drop exact repeats (start on a cell centre)
    pts = pts[keep]
    wps = _string_pull(pts, obstacles, safety) if len(pts) > 1 else pts
    return wps, len(cells), centres


# ------------------------------------------------------------------------------- planning from a pose


def turn_arc(start_xy: Sequence[float], heading_rad: float, turn_rad: float, radius_m: float,
             spacing_m: float) -> tuple[np.ndarray, float]:
    """Points (k, 2) of a circular arc of radius radius_m from a pose, turning by turn_rad (> 0: to starboard,
    the heading increasing), at most spacing_m apart (the start point first, the end point last), and the
    heading at its end."""
    x0, y0 = float(start_xy[0]), float(start_xy[1])
    s = 1.0 if turn_rad >= 0.0 else -1.0
    sweep = abs(float(turn_rad))
    n = max(1, int(math.ceil(radius_m * sweep / max(spacing_m, 1e-6))))
    phi = np.linspace(0.0, sweep, n + 1)
    a0 = heading_rad + s * 0.5 * math.pi  # from the start towards the centre
    cx, cy = x0 + radius_m * math.cos(a0), y0 + radius_m * math.sin(a0)
    ang = a0 + s * phi
    pts = np.column_stack([cx - radius_m * np.cos(ang), cy - radius_m * np.sin(ang)])
    pts[0] = (x0, y0)
    return pts, wrap_pi(heading_rad + s * sweep)


def _turn_first(th: float, plain: HomingPlan, f: _Field, start: tuple[float, float], h0: float,
                goal: tuple[float, float], obstacles: tuple[Obstacle, ...], workspace: Workspace, safety: float,
                need: float, radius_m: float) -> tuple[float, np.ndarray, int, np.ndarray, float] | None:
    """One candidate of plan_home_from_pose: the arc turning by th from the start pose, the NF1 plan from its
    end (plan_home's own for th = 0) and the turn onto its first leg; (cost, waypoints, cells, cell centres, th),
    or None when it comes closer than `need` to an obstacle or leaves the workspace."""
    spacing = 0.25 * radius_m
    arc, hq = turn_arc(start, h0, th, radius_m, spacing)
    q = (float(arc[-1, 0]), float(arc[-1, 1]))
    if th != 0.0 and (not workspace.contains(q) or points_clearance(arc, obstacles) < need):
        return None
    if th == 0.0:
        wps, cells, centres = plain.waypoints, plain.grid_path_cells, plain.grid_path_xy
    else:
        qcell, _ = _snap(q, f.grid, obstacles, "start")
        if qcell is None or not np.isfinite(f.nf1[qcell]):
            return None
        wps, cells, centres = _descent(f, qcell, q, goal, obstacles, safety)
    rem = 0.0
    if len(wps) > 1:
        d = wps[1] - wps[0]
        rem = wrap_pi(math.atan2(d[1], d[0]) - hq) if np.any(d != 0.0) else 0.0
    if abs(rem) > 1e-9:
        # the turn onto the first leg is part of the path the vehicle is given (a follower of straight legs
        # does not fly a reversal on a circle: it cuts towards the next leg), then straight to the leg's end
        turn_in, _ = turn_arc(wps[0], hq, rem, radius_m, spacing)
        if points_clearance(turn_in, obstacles) < need:
            return None
        wps = np.vstack([turn_in, wps[1:]])
        if obstacles and float(segments_clearance(wps[:-1], wps[1:], obstacles).min()) < need - 1e-6:
            return None
    cost = radius_m * abs(th) + float(np.sum(np.hypot(*np.diff(wps, axis=0).T))) + radius_m * abs(rem)
    full = np.vstack([arc[:-1], wps]) if th != 0.0 else np.asarray(wps)
    return cost, full, cells, centres, th


def plan_home_from_pose(
    start_xy: Sequence[float],
    start_heading_rad: float,
    goal_xy: Sequence[float],
    obstacles: Sequence[Obstacle],
    workspace: Workspace,
    safety_radius_m: float,
    params: PotentialParams,
    turn_radius_m: float,
    turn_step_rad: float = math.radians(15.0),
) -> HomingPlan:
    """A homing plan (plan_home) that a vehicle at the start pose can fly: it turns on a circle of at least
    turn_radius_m, so a first leg that needs a large turn towards a near obstacle would take it into the
    obstacle before it is on the leg.

    Candidates: an arc from the start pose turning by theta (0, +-turn_step, ... +-pi, both sides) at
    turn_radius_m, then the NF1 plan (one wavefront from the goal for all) from the arc's end. A candidate is
    feasible when its arc and the turn it still needs at the arc's end onto its first leg (again flown at
    turn_radius_m) keep the safety radius from every obstacle (or, when the start is already closer than
    that, the start's clearance); its cost is the arc length, plus the plan's length, plus turn_radius_m times
    that remaining turn. The cheapest feasible candidate is returned, its waypoints the arc's points (about a
    quarter of the radius apart), the remaining turn's points, then the plan's from the end of its first leg
    (the leg re-aimed from where the turn ends, and checked again); when no candidate is feasible, the plain
    plan_home from the start, marked turn_feasible=False. theta = 0 with no remaining turn is plan_home's own
    plan."""
    start = finite_pair(start_xy, "start_xy")
    goal = finite_pair(goal_xy, "goal_xy")
    h0 = float(start_heading_rad)
    if not (math.isfinite(h0) and math.isfinite(float(turn_radius_m)) and turn_radius_m > 0.0 and turn_step_rad > 0.0):
        raise ValueError("start heading must be finite; turn radius and turn step must be > 0")
    _check_safety(safety_radius_m)
    safety = float(safety_radius_m)
    obstacles = tuple(obstacles)
    plain, field_ = _plan_home(start, goal, obstacles, workspace, safety, params)
    if not plain.found:
        return plain
    assert field_ is not None  # a plan was found on it
    need = min(safety, points_clearance(np.array([start]), obstacles))
    n = int(math.floor(math.pi / turn_step_rad + 1e-9))
    thetas = [0.0] + [s * k * turn_step_rad for k in range(1, n + 1) for s in (1.0, -1.0)]
    best: tuple[float, np.ndarray, int, np.ndarray, float] | None = None
    for th in thetas:
        cand = _turn_first(th, plain, field_, start, h0, goal, obstacles, workspace, safety, need,
                           float(turn_radius_m))
        if cand is not None and (best is None or cand[0] < best[0]):
            best = cand
    if best is None:
        return replace(plain, turn_feasible=False)
    _, full, cells, centres, th = best
    if len(full) > 1 and obstacles:
        clr = float(segments_clearance(full[:-1], full[1:], obstacles).min())
    else:
        clr = points_clearance(full, obstacles)
    reason = f"path found (from the start pose: an arc of {math.degrees(th):+.0f} deg first)" if th else plain.reason
    return HomingPlan(True, _ro(full), reason, clr, plain.cells_expanded, cells, _ro(centres))
