"""Load and validate a simulator scenario (configs/scenarios/*.toml) into frozen dataclasses in SI units and
radians: the run, the vehicle's start, the ocean current, obstacles, the LBL network, the sensors, the
floating dock with its nodes and terminal-homing sensor, and the docking judge.

Conventions: x north, y east, z down (m); headings from north towards east; a current direction is where the
water flows TO. The dock frame has x forward along the dock axis (the direction the vehicle heads when it
enters), y to starboard, z down from the dock's depth; its origin is the entrance.

Random streams: `component_rng(seed, name)` (and `Scenario.rng(name)`) give each simulator component its own
numpy Generator from the scenario seed, keyed by the component's name (SeedSequence with a spawn key from the
name), so adding a component or drawing more numbers in one never changes another's stream.

The obstacles are the shared `geometry.planar.Circle` / `Polygon`, the ones the homing planner, the fence
and the simulator's judge measure distances to; the dock frame is `geometry.frames`.
"""
from __future__ import annotations

import math
import zlib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from configs.schema import CONFIG_DIR, ConfigError, Table, read_toml_extending
from configs.vehicle import VehicleConfig, load_vehicle
from geometry.frames import dock_to_ned, ned_to_dock
from geometry.planar import Circle, Obstacle, Polygon, polygon_problem

DEFAULT_SCENARIO = CONFIG_DIR / "scenarios" / "dock.toml"
DEFAULT_VEHICLE_FILE = "vehicles/nps_auv.toml"

__all__ = [
    "DEFAULT_SCENARIO",
    "RunConfig",
    "VehicleStart",
    "CurrentConfig",
    "Circle",
    "Polygon",
    "Obstacle",
    "BeaconConfig",
    "LblConfig",
    "AhrsConfig",
    "DepthSensorConfig",
    "DvlConfig",
    "SensorsConfig",
    "DockNode",
    "UsblConfig",
    "DockConfig",
    "JudgeConfig",
    "PLANT_GROUPS",
    "PlantConfig",
    "Scenario",
    "component_rng",
    "load_scenario",
]


def component_rng(seed: int, name: str) -> np.random.Generator:
    """The random stream of one simulator component: independent of every other name's stream."""
    return np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(zlib.crc32(name.encode()),)))




# ------------------------------------------------------------------------------------------------ sections


@dataclass(frozen=True)
class RunConfig:
    seed: int
    time_limit_s: float
    step_s: float


@dataclass(frozen=True)
class VehicleStart:
    """Vehicle file and initial state: position, depth, heading, surge speed and the propeller speed that
    holds it (one of the two is given in the file, the other follows from the vehicle's advance ratio)."""

    file: str
    north_m: float
    east_m: float
    depth_m: float
    heading_rad: float
    speed_m_s: float
    propeller_rpm: float
    length_m: float
    config: VehicleConfig = field(repr=False, compare=False)
    # the position prior the vehicle starts with (a surface fix carried down): its 1-sigma per horizontal axis,
    # sent once at the start as AUV_POSITION_FIX with an error drawn from that sigma; 0: none
    prior_sigma_m: float = 0.0

    @property
    def position_ned(self) -> np.ndarray:
        return np.array([self.north_m, self.east_m, self.depth_m])


@dataclass(frozen=True)
class CurrentConfig:
    """Constant part (speed, direction it flows towards) plus a first-order Gauss-Markov part per horizontal
    axis with time constant gm_tau_s and stationary standard deviation gm_sigma_m_s."""

    speed_m_s: float
    direction_rad: float
    gm_tau_s: float
    gm_sigma_m_s: float

    @property
    def mean_ned(self) -> np.ndarray:
        u = self.speed_m_s
        return np.array([u * math.cos(self.direction_rad), u * math.sin(self.direction_rad), 0.0])


@dataclass(frozen=True)
class BeaconConfig:
    """An LBL transponder. on_dock: it is a dock node (position_ned is then its position at the dock's mean
    pose, and the simulator moves it with the dock's drift); otherwise a moored beacon at a fixed position."""

    id: int
    position_ned: tuple[float, float, float]
    on_dock: bool


@dataclass(frozen=True)
class LblConfig:
    beacons: tuple[BeaconConfig, ...]
    ping_period_s: float = 2.0
    sound_speed_m_s: float = 1500.0
    range_sigma_m: float = 0.5
    outlier_rate: float = 0.05
    outlier_min_m: float = 20.0
    outlier_max_m: float = 700.0
    dropout_rate: float = 0.10
    max_range_m: float = 4000.0
    # share of the outliers that are a surface- or seabed-reflected reply (the rest: uniform gross errors);
    # the reflection's extra path follows from the geometry (image method, flat surface and floor)
    multipath_share: float = 0.0
    water_depth_m: float = 50.0  # the floor of the seabed reflection: [sensors.dvl] water_depth_m


@dataclass(frozen=True)
class AhrsConfig:
    """Per-axis (roll, pitch, yaw) and (p, q, r) white noise and bias: bias(0) = constant + N(0, bias_sigma),
    then a random walk with the given intensity (per sqrt(s)). Radians and rad/s."""

    rate_hz: float = 50.0
    angle_sigma_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)
    angle_bias_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)
    angle_bias_sigma_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)
    angle_bias_walk_rad_sqrt_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rate_sigma_rad_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rate_bias_rad_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rate_bias_sigma_rad_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rate_bias_walk_rad_s_sqrt_s: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class DepthSensorConfig:
    rate_hz: float = 10.0
    atmosphere_hpa: float = 1013.25
    rho_kg_m3: float = 1025.0
    g_m_s2: float = 9.81
    sigma_hpa: float = 2.0


@dataclass(frozen=True)
class DvlConfig:
    rate_hz: float = 5.0
    sigma_m_s: float = 0.01
    water_depth_m: float = 50.0
    min_altitude_m: float = 0.5
    max_altitude_m: float = 80.0
    lock_loss_rate: float = 0.0
    water_track: bool = False  # also a water-track sample (velocity through the water) with every bottom one
    water_sigma_m_s: float = 0.02  # its white noise per body axis


@dataclass(frozen=True)
class SensorsConfig:
    ahrs: AhrsConfig
    depth: DepthSensorConfig
    dvl: DvlConfig


@dataclass(frozen=True)
class DockNode:
    """A node moored around the dock: its id and its position (m) in the dock frame at the dock's MEAN
    heading. The simulator moves it with the dock's drift (translation) but not with its yaw wander, so the
    layout keeps the mean heading while the entrance axis yaws."""

    id: int
    position_dock: tuple[float, float, float]


@dataclass(frozen=True)
class UsblConfig:
    enabled: bool = True
    max_range_m: float = 50.0
    rate_hz: float = 1.0
    range_sigma_m: float = 0.1
    bearing_sigma_rad: float = math.radians(1.0)
    elevation_sigma_rad: float = math.radians(1.0)
    dropout_rate: float = 0.0
    outlier_rate: float = 0.0  # share of the fixes with a gross error: range + U(0, outlier_range_m), bearing
    outlier_range_m: float = 10.0  # + U(-outlier_bearing, +outlier_bearing) (a reflected or mistaken reply)
    outlier_bearing_rad: float = math.radians(20.0)
    latency_s: float = 0.0  # a fix reaches the vehicle this long after it was measured (stamped when measured)


@dataclass(frozen=True)
class DockConfig:
    """Mean pose (origin north/east/depth, axis heading), the bounds and time scale of the wander, the
    acoustic report and the nodes. drift_m bounds the origin's horizontal wander, which the nodes follow;
    yaw_rad is the bound of the entrance axis' heading wander (+-), which the nodes do not follow."""

    north_m: float
    east_m: float
    depth_m: float
    axis_heading_rad: float
    nodes: tuple[DockNode, ...]
    docking_node_id: int
    drift_m: float = 1.0
    yaw_rad: float = math.radians(20.0)
    wander_time_s: float = 300.0
    report_period_s: float = 10.0
    report_latency_s: float = 1.0
    report_position_sigma_m: float = 0.3
    report_heading_sigma_rad: float = math.radians(0.5)
    usbl: UsblConfig = UsblConfig()
    report_loss_rate: float = 0.0  # share of the acoustic pose reports that never arrive

    @property
    def mean_position_ned(self) -> np.ndarray:
        return np.array([self.north_m, self.east_m, self.depth_m])

    def node_positions_ned(self) -> dict[int, np.ndarray]:
        """The nodes' NED positions at the mean pose (the simulator adds the dock's drift offset)."""
        return {
            n.id: dock_to_ned(n.position_dock, self.mean_position_ned, self.axis_heading_rad) for n in self.nodes
        }


@dataclass(frozen=True)
class JudgeConfig:
    """Docking judge settings. The loader fills time_limit_s (from [run]), vehicle_length_m (from the
    vehicle file) and obstacles (from [[obstacles]])."""

    lateral_window_m: float = 0.5
    vertical_window_m: float = 0.5
    heading_tol_rad: float = math.radians(10.0)
    pitch_tol_rad: float = math.radians(15.0)
    speed_min_m_s: float = 0.3
    speed_max_m_s: float = 2.0
    hull_radius_m: float = 0.3
    platform_length_m: float = 6.0
    platform_width_m: float = 4.0
    platform_height_m: float = 2.0
    vehicle_length_m: float = 5.3
    time_limit_s: float = math.inf
    obstacles: tuple[Obstacle, ...] = ()
    water_depth_m: float = math.inf  # the flat sea floor ([sensors.dvl] water_depth_m): touching it is contact


# [[faults]]: kind -> its parameters (name -> bounds). What each does and what the autopilot is expected to do
# about it: docs/faults.md. fin: 0 rudder, 1 stern plane, 2 bow port, 3 bow starboard.
FAULT_KINDS: dict[str, dict[str, tuple[float, float]]] = {
    "fin_jam": {"fin": (0, 3), "angle_deg": (-25.0, 25.0)},  # the fin stuck at an angle (and reported there)
    "fin_offset": {"fin": (0, 3), "offset_deg": (-25.0, 25.0)},  # the fin off its reported angle
    "fin_loss": {"fin": (0, 3)},  # the fin gone: no force; the servo still turns and reports
    "prop_degraded": {"thrust_factor": (0.0, 1.0)},  # thrust x k (fouled or damaged blades)
    "prop_lost": {},  # no thrust; the motor still reports its speed
    "beacon_dead": {"beacon": (0, 1000)},  # one LBL beacon (by id) silent
    "acoustics_lost": {},  # every LBL range, USBL fix and dock report lost
    "usbl_off": {},  # the dock's USBL fixes lost
    "dvl_lost": {},  # DVL bottom lock lost
    "depth_stuck": {},  # the pressure sensor repeats its last reading
    "depth_bias": {"bias_m": (-100.0, 100.0)},  # the pressure sensor reads this much deeper
    "heading_step": {"step_deg": (-180.0, 180.0)},  # the AHRS heading jumps by this much
    "actuator_fault": {},  # the fin node reports an actuator fault (FIN_STATUS fault_actuator)
    "sim_stall": {"stall_s": (0.01, 60.0)},  # the simulator stops for this long of wall time at start_s, once
}


@dataclass(frozen=True)
class FaultSpec:
    """One scheduled fault: active for start_s <= t < start_s + duration_s (simulated time)."""

    kind: str
    start_s: float
    duration_s: float = math.inf
    params: tuple[tuple[str, float], ...] = ()

    def active(self, t_s: float) -> bool:
        return self.start_s <= t_s < self.start_s + self.duration_s

    def param(self, name: str) -> float:
        return dict(self.params)[name]


def parse_fault(text: str, where: str = "--fault") -> FaultSpec:
    """KIND@START[+DURATION][:NAME=VALUE,...], e.g. fin_jam@30:fin=0,angle_deg=15 or dvl_lost@60+30 (the
    command-line form of a [[faults]] entry); ValueError naming what is wrong."""
    head, _, rest = text.partition(":")
    kind, _, when = head.partition("@")
    start, _, dur = when.partition("+")
    doc: dict[str, Any] = {"kind": kind.strip(), "start_s": _float_text(start, where, text)}
    if dur:
        doc["duration_s"] = _float_text(dur, where, text)
    for item in filter(None, rest.split(",")):
        name, eq, value = item.partition("=")
        if not eq:
            raise ValueError(f"{where} {text!r}: expected NAME=VALUE, got {item!r}")
        doc[name.strip()] = _float_text(value.strip(), where, text)
    try:
        return _fault(Table(doc, where, "fault"), where)
    except ConfigError as exc:
        raise ValueError(f"{where} {text!r}: {exc.key}: {exc.problem}") from None


def _float_text(v: str, where: str, text: str) -> float:
    try:
        return float(v)
    except ValueError:
        raise ValueError(f"{where} {text!r}: {v!r} is not a number") from None


def _fault(t: Table, path: Path | str) -> FaultSpec:
    kind = t.string("kind", tuple(FAULT_KINDS))
    start = t.number("start_s", 0.0, 1e7)
    dur = t.number("duration_s", 0.0, 1e7) if t.has("duration_s") else math.inf  # absent: to the end
    params = []
    for name, (lo, hi) in FAULT_KINDS[kind].items():
        v = t.number(name, lo, hi)
        if name in ("fin", "beacon") and v != int(v):
            raise ConfigError(path, t.key(name), f"expected a whole number, got {v}")
        params.append((name, float(v)))
    t.finish()
    return FaultSpec(kind, start, dur, tuple(params))


def _faults(root: Table, path: Path) -> tuple[FaultSpec, ...]:
    raw = root._get("faults", [])
    if not isinstance(raw, list):
        raise ConfigError(path, "faults", "expected an array of tables ([[faults]])")
    return tuple(_fault(Table(entry, path, f"faults[{i}]"), path) for i, entry in enumerate(raw))


@dataclass(frozen=True)
class FinNodeConfig:
    """The simulated fin and propeller node on CAN."""

    command_timeout_s: float = 0.2  # simulated time without a valid command before neutral + propeller stop
    heartbeat_period_s: float = 1.0


# Hydrodynamic derivatives of each [plant] group (configs/vehicles/nps_auv.toml names): the linear terms of the
# decoupled models of eqs. (11)-(12) that the laws are designed on, with their propeller-coupling twins.
PLANT_GROUPS: dict[str, tuple[str, ...]] = {
    "yaw_sway_scale": ("Yv", "Yr", "Nv", "Nr"),
    "pitch_heave_scale": ("Zw", "Zq", "Muw", "Muq", "Zwn", "Zqn", "Mwn", "Mqn"),
    "rudder_scale": ("Ydr", "Ndr"),
    "stern_plane_scale": ("Zds", "Mds", "Zdsn", "Mdsn"),
}


@dataclass(frozen=True)
class PlantConfig:
    """How the simulated vehicle differs from its vehicle file (the autopilot designs on the file and never
    sees this): factors on groups of derivatives (PLANT_GROUPS) and on single ones, on the hull's surge drag
    (the |u| u part of the propeller-hull surge force), a net buoyancy (N, positive = heavy: W - B) and a
    fixed offset of each fin (rudder, stern plane, bow port, bow starboard; rad) between the angle the servo
    reports and the angle the water sees."""

    derivative_scale: tuple[tuple[str, float], ...] = ()
    surge_drag_scale: float = 1.0
    net_buoyancy_n: float = 0.0
    fin_offset_rad: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)

    @property
    def nominal(self) -> bool:
        return (all(f == 1.0 for _, f in self.derivative_scale) and self.surge_drag_scale == 1.0
                and self.net_buoyancy_n == 0.0 and not any(self.fin_offset_rad))

    @staticmethod
    def from_groups(groups: dict[str, float], derivatives: dict[str, float] | None = None,
                    surge_drag_scale: float = 1.0, net_buoyancy_n: float = 0.0,
                    fin_offset_rad: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)) -> PlantConfig:
        """Group factors ({"rudder_scale": 0.8, ...}) expanded to their derivatives; single-derivative factors
        multiply on top."""
        scale: dict[str, float] = {}
        for g, f in groups.items():
            for name in PLANT_GROUPS[g]:
                scale[name] = scale.get(name, 1.0) * f
        for name, f in (derivatives or {}).items():
            scale[name] = scale.get(name, 1.0) * f
        changed = tuple(sorted((n, f) for n, f in scale.items() if f != 1.0))
        return PlantConfig(changed, surge_drag_scale, net_buoyancy_n, fin_offset_rad)

    def apply(self, vehicle: VehicleConfig) -> VehicleConfig:
        """The simulated vehicle: the file's data with these deviations (the fin offset is the world's)."""
        if self.nominal:
            return vehicle
        out = vehicle.with_scaled_derivatives(dict(self.derivative_scale))
        return replace(out, buoyancy_n=vehicle.weight_n - self.net_buoyancy_n, surge_drag_scale=self.surge_drag_scale)


@dataclass(frozen=True)
class Scenario:
    path: str
    run: RunConfig
    vehicle: VehicleStart
    current: CurrentConfig
    obstacles: tuple[Obstacle, ...]
    lbl: LblConfig
    sensors: SensorsConfig
    dock: DockConfig
    judge: JudgeConfig
    fin_node: FinNodeConfig = FinNodeConfig()
    plant: PlantConfig = PlantConfig()
    faults: tuple[FaultSpec, ...] = ()  # [[faults]], scheduled in simulated time (sitl.faults)

    def rng(self, name: str) -> np.random.Generator:
        """The independent random stream of component `name` (e.g. "current", "lbl", "ahrs", "depth",
        "dvl", "dock", "usbl") for this scenario's seed."""
        return component_rng(self.run.seed, name)


# ------------------------------------------------------------------------------------------------ loading

_XY_M = 1.0e5  # bound of horizontal positions (m)


def _pair_list(t: Table, name: str, lo: float, hi: float) -> list[tuple[float, float]]:
    raw = t._get(name)
    key = t.key(name)
    if not isinstance(raw, list) or len(raw) < 3:
        raise ConfigError(t.path, key, f"expected a list of at least 3 [north, east] pairs, got {raw!r}")
    out = []
    for i, v in enumerate(raw):
        ok = isinstance(v, list) and len(v) == 2 and all(
            not isinstance(x, bool) and isinstance(x, (int, float)) and math.isfinite(x) and lo <= x <= hi for x in v
        )
        if not ok:
            raise ConfigError(t.path, f"{key}[{i}]", f"expected a [north, east] pair in [{lo}, {hi}], got {v!r}")
        out.append((float(v[0]), float(v[1])))
    return out


def _check_polygon(path: Path, key: str, verts: list[tuple[float, float]]) -> tuple[tuple[float, float], ...]:
    ring, problem = polygon_problem(verts)
    if problem is not None:
        raise ConfigError(path, key, problem)
    return ring


def _obstacles(root: Table, path: Path) -> tuple[Obstacle, ...]:
    raw = root._get("obstacles", [])
    if not isinstance(raw, list):
        raise ConfigError(path, "obstacles", "expected an array of tables ([[obstacles]])")
    out: list[Obstacle] = []
    for i, entry in enumerate(raw):
        t = Table(entry, path, f"obstacles[{i}]")
        if t.has("center_m") == t.has("vertices_m"):
            raise ConfigError(path, t.prefix, "give either center_m and radius_m (a circle) or vertices_m (a polygon)")
        if t.has("center_m"):
            c = t.vector("center_m", 2, -_XY_M, _XY_M)
            out.append(Circle((c[0], c[1]), t.number("radius_m", 0.01, 1e4)))
        else:
            verts = _pair_list(t, "vertices_m", -_XY_M, _XY_M)
            out.append(Polygon(_check_polygon(path, t.key("vertices_m"), verts)))
        t.finish()
    return tuple(out)


def _deg3(t: Table, name: str, hi: float) -> tuple[float, float, float]:
    if not t.has(name):
        return (0.0, 0.0, 0.0)
    return tuple(math.radians(x) for x in t.vector(name, 3, 0.0, hi))  # type: ignore[return-value]


def _deg3_signed(t: Table, name: str, hi: float) -> tuple[float, float, float]:
    if not t.has(name):
        return (0.0, 0.0, 0.0)
    return tuple(math.radians(x) for x in t.vector(name, 3, -hi, hi))  # type: ignore[return-value]


def _rate(t: Table, name: str, step_s: float) -> float:
    r = t.number(name, 1e-4, 1.0e4)
    if r * step_s > 1.0 + 1e-9:
        raise ConfigError(t.path, t.key(name), f"{r} Hz is faster than the simulation step ({1.0 / step_s:g} Hz)")
    return r


def _boolean(t: Table, name: str, default: Any = ...) -> bool:
    v = t._get(name, default)
    if not isinstance(v, bool):
        raise ConfigError(t.path, t.key(name), f"expected true or false, got {v!r}")
    return v


def _vehicle(root: Table, path: Path) -> VehicleStart:
    t = root.table("vehicle")
    file = t.string("file", default=DEFAULT_VEHICLE_FILE)
    vpath = Path(file) if Path(file).is_absolute() else CONFIG_DIR / file
    if not vpath.is_file():
        raise ConfigError(path, t.key("file"), f"vehicle file {vpath} not found")
    vcfg = load_vehicle(vpath)  # its own errors name the vehicle file and key
    if t.has("speed_m_s") == t.has("propeller_rpm"):
        raise ConfigError(path, t.key("speed_m_s"), "give exactly one of speed_m_s and propeller_rpm")
    if t.has("speed_m_s"):
        speed = t.number("speed_m_s", 0.0, 5.0)
        rpm = vcfg.propeller_rpm_for_speed(speed)
        if rpm > vcfg.prop_max_rpm:
            raise ConfigError(path, t.key("speed_m_s"),
                              f"needs {rpm:.0f} rpm, above the maximum {vcfg.prop_max_rpm:.0f}")
    else:
        rpm = t.number("propeller_rpm", 0.0, vcfg.prop_max_rpm)
        speed = rpm * 2.0 * math.pi / 60.0 * vcfg.prop_advance_k_m
    out = VehicleStart(
        file=str(vpath),
        north_m=t.number("north_m", -1e5, 1e5),
        east_m=t.number("east_m", -1e5, 1e5),
        depth_m=t.number("depth_m", 0.0, 1000.0),
        heading_rad=math.radians(t.number("heading_deg", -360.0, 360.0)),
        speed_m_s=speed,
        propeller_rpm=rpm,
        length_m=vcfg.length_m,
        config=vcfg,
        prior_sigma_m=t.number("prior_sigma_m", 0.0, 1000.0, default=0.0),
    )
    t.finish()
    return out


def _dock(root: Table, path: Path, current: CurrentConfig, step_s: float) -> DockConfig:
    t = root.table("dock")
    if t.has("axis_heading_deg"):
        heading = math.radians(t.number("axis_heading_deg", -360.0, 360.0))
    else:
        heading = current.direction_rad + math.pi  # a moored dock weathervanes into the current
    heading = math.atan2(math.sin(heading), math.cos(heading))
    raw_nodes = t._get("nodes")
    if not isinstance(raw_nodes, list) or not 1 <= len(raw_nodes) <= 16:
        raise ConfigError(path, t.key("nodes"), "expected 1..16 [[dock.nodes]] tables")
    nodes = []
    for i, entry in enumerate(raw_nodes):
        nt = Table(entry, path, f"dock.nodes[{i}]")
        xyz = nt.vector("position_m", 3, -1e4, 1e4)
        nodes.append(DockNode(nt.integer("id", 0, 65535), (xyz[0], xyz[1], xyz[2])))
        nt.finish()
    ids = [n.id for n in nodes]
    if len(set(ids)) != len(ids):
        raise ConfigError(path, t.key("nodes"), f"node ids must be unique, got {ids}")
    dock_id = t.integer("docking_node_id", 0, 65535)
    if dock_id not in ids:
        raise ConfigError(path, t.key("docking_node_id"), f"{dock_id} is not one of the node ids {ids}")
    u = t.table("usbl")
    usbl = UsblConfig(
        enabled=_boolean(u, "enabled"),
        max_range_m=u.number("max_range_m", 0.1, 1e4),
        rate_hz=_rate(u, "rate_hz", step_s),
        range_sigma_m=u.number("range_sigma_m", 0.0, 100.0),
        bearing_sigma_rad=math.radians(u.number("bearing_sigma_deg", 0.0, 90.0)),
        elevation_sigma_rad=math.radians(u.number("elevation_sigma_deg", 0.0, 90.0)),
        dropout_rate=u.number("dropout_rate", 0.0, 1.0, default=0.0),
        outlier_rate=u.number("outlier_rate", 0.0, 1.0, default=0.0),
        outlier_range_m=u.number("outlier_range_m", 0.0, 1e3, default=10.0),
        outlier_bearing_rad=math.radians(u.number("outlier_bearing_deg", 0.0, 180.0, default=20.0)),
        latency_s=u.number("latency_s", 0.0, 10.0, default=0.0),
    )
    u.finish()
    cfg = DockConfig(
        north_m=t.number("north_m", -1e5, 1e5),
        east_m=t.number("east_m", -1e5, 1e5),
        depth_m=t.number("depth_m", 0.0, 1000.0),
        axis_heading_rad=heading,
        nodes=tuple(nodes),
        docking_node_id=dock_id,
        drift_m=t.number("drift_m", 0.0, 100.0),
        yaw_rad=math.radians(t.number("yaw_deg", 0.0, 90.0)),
        wander_time_s=t.number("wander_time_s", 1.0, 1e5),
        report_period_s=t.number("report_period_s", step_s, 3600.0),
        report_latency_s=t.number("report_latency_s", 0.0, 60.0),
        report_position_sigma_m=t.number("report_position_sigma_m", 0.0, 100.0),
        report_heading_sigma_rad=math.radians(t.number("report_heading_sigma_deg", 0.0, 45.0)),
        usbl=usbl,
        report_loss_rate=t.number("report_loss_rate", 0.0, 1.0, default=0.0),
    )
    t.finish()
    return cfg


def _lbl(root: Table, path: Path, dock: DockConfig, water_depth_m: float) -> LblConfig:
    t = root.table("lbl")
    beacons: list[BeaconConfig] = []
    if _boolean(t, "dock_beacons", default=True):
        for nid, pos in dock.node_positions_ned().items():
            beacons.append(BeaconConfig(nid, tuple(float(x) for x in pos), True))  # type: ignore[arg-type]
    raw = t._get("fixed", [])
    if not isinstance(raw, list):
        raise ConfigError(path, t.key("fixed"), "expected an array of tables ([[lbl.fixed]])")
    for i, entry in enumerate(raw):
        ft = Table(entry, path, f"lbl.fixed[{i}]")
        bid = ft.integer("id", 0, 65535)
        if any(b.id == bid for b in beacons):
            raise ConfigError(path, ft.key("id"), f"beacon id {bid} is already used")
        beacons.append(BeaconConfig(bid, tuple(ft.vector("position_m", 3, -1e5, 1e5)), False))  # type: ignore[arg-type]
        ft.finish()
    if not beacons:
        raise ConfigError(path, t.key("dock_beacons"), "no beacon: no dock beacons and no [[lbl.fixed]]")
    cfg = LblConfig(
        beacons=tuple(beacons),
        ping_period_s=t.number("ping_period_s", 0.05, 600.0),
        sound_speed_m_s=t.number("sound_speed_m_s", 1400.0, 1600.0),
        range_sigma_m=t.number("range_sigma_m", 0.0, 100.0),
        outlier_rate=t.number("outlier_rate", 0.0, 1.0),
        outlier_min_m=t.number("outlier_min_m", 0.0, 1e4),
        outlier_max_m=t.number("outlier_max_m", 0.0, 1e4),
        dropout_rate=t.number("dropout_rate", 0.0, 1.0),
        max_range_m=t.number("max_range_m", 1.0, 1e5, default=4000.0),
        multipath_share=t.number("outlier_multipath_share", 0.0, 1.0, default=0.0),
        water_depth_m=water_depth_m,
    )
    if cfg.outlier_max_m < cfg.outlier_min_m:
        raise ConfigError(path, t.key("outlier_max_m"), "must be >= outlier_min_m")
    t.finish()
    return cfg


def _sensors(root: Table, path: Path, step_s: float) -> SensorsConfig:
    s = root.table("sensors")
    a = s.table("ahrs")
    ahrs = AhrsConfig(
        rate_hz=_rate(a, "rate_hz", step_s),
        angle_sigma_rad=_deg3(a, "angle_sigma_deg", 45.0),
        angle_bias_rad=_deg3_signed(a, "angle_bias_deg", 45.0),
        angle_bias_sigma_rad=_deg3(a, "angle_bias_sigma_deg", 45.0),
        angle_bias_walk_rad_sqrt_s=_deg3(a, "angle_bias_walk_deg_sqrt_s", 10.0),
        rate_sigma_rad_s=_deg3(a, "rate_sigma_deg_s", 45.0),
        rate_bias_rad_s=_deg3_signed(a, "rate_bias_deg_s", 45.0),
        rate_bias_sigma_rad_s=_deg3(a, "rate_bias_sigma_deg_s", 45.0),
        rate_bias_walk_rad_s_sqrt_s=_deg3(a, "rate_bias_walk_deg_s_sqrt_s", 10.0),
    )
    d = s.table("depth")
    depth = DepthSensorConfig(
        rate_hz=_rate(d, "rate_hz", step_s),
        atmosphere_hpa=d.number("atmosphere_hpa", 800.0, 1200.0),
        rho_kg_m3=d.number("rho_kg_m3", 990.0, 1050.0),
        g_m_s2=d.number("g_m_s2", 9.7, 9.9),
        sigma_hpa=d.number("sigma_hpa", 0.0, 1000.0),
    )
    v = s.table("dvl")
    dvl = DvlConfig(
        rate_hz=_rate(v, "rate_hz", step_s),
        sigma_m_s=v.number("sigma_m_s", 0.0, 10.0),
        water_depth_m=v.number("water_depth_m", 0.0, 12000.0),
        min_altitude_m=v.number("min_altitude_m", 0.0, 1000.0),
        max_altitude_m=v.number("max_altitude_m", 0.0, 12000.0),
        lock_loss_rate=v.number("lock_loss_rate", 0.0, 1.0, default=0.0),
        water_track=_boolean(v, "water_track", default=False),
        water_sigma_m_s=v.number("water_sigma_m_s", 0.0, 10.0, default=0.02),
    )
    if dvl.max_altitude_m < dvl.min_altitude_m:
        raise ConfigError(path, v.key("max_altitude_m"), "must be >= min_altitude_m")
    for tab in (a, d, v, s):
        tab.finish()
    return SensorsConfig(ahrs, depth, dvl)


def _judge(root: Table, path: Path, run: RunConfig, length_m: float, obstacles: tuple[Obstacle, ...],
           water_depth_m: float) -> JudgeConfig:
    t = root.table("judge")
    cfg = JudgeConfig(
        lateral_window_m=t.number("lateral_window_m", 0.01, 10.0),
        vertical_window_m=t.number("vertical_window_m", 0.01, 10.0),
        heading_tol_rad=math.radians(t.number("heading_tol_deg", 0.1, 90.0)),
        pitch_tol_rad=math.radians(t.number("pitch_tol_deg", 0.1, 90.0, default=15.0)),
        speed_min_m_s=t.number("speed_min_m_s", 0.0, 10.0),
        speed_max_m_s=t.number("speed_max_m_s", 0.0, 10.0),
        hull_radius_m=t.number("hull_radius_m", 0.01, 5.0),
        platform_length_m=t.number("platform_length_m", 0.1, 100.0),
        platform_width_m=t.number("platform_width_m", 0.1, 100.0),
        platform_height_m=t.number("platform_height_m", 0.1, 100.0),
        vehicle_length_m=length_m,
        time_limit_s=run.time_limit_s,
        obstacles=obstacles,
        water_depth_m=water_depth_m,
    )
    if cfg.speed_max_m_s <= cfg.speed_min_m_s:
        raise ConfigError(path, t.key("speed_max_m_s"), "must be larger than speed_min_m_s")
    if 2.0 * cfg.lateral_window_m > cfg.platform_width_m or 2.0 * cfg.vertical_window_m > cfg.platform_height_m:
        raise ConfigError(path, t.key("lateral_window_m"), "the entry window must fit in the platform's face")
    t.finish()
    return cfg


def _plant(root: Table, path: Path, vehicle: VehicleStart) -> PlantConfig:
    """[plant] (optional): the simulated vehicle's deviations from its file."""
    if not root.has("plant"):
        return PlantConfig()
    t = root.table("plant")
    groups = {g: t.number(g, 0.1, 10.0, default=1.0) for g in PLANT_GROUPS}
    singles: dict[str, float] = {}
    if t.has("derivatives"):
        d = t.table("derivatives")
        known = set(vehicle.config.hydro) | set(vehicle.config.added_mass)
        for name in list(d.data):
            if name not in known:
                raise ConfigError(path, d.key(name), "not a derivative of the vehicle file")
            singles[name] = d.number(name, 0.1, 10.0)
        d.finish()
    w = vehicle.config.weight_n
    offsets = t.vector("fin_offset_deg", 4, -10.0, 10.0) if t.has("fin_offset_deg") else [0.0] * 4
    cfg = PlantConfig.from_groups(
        groups, singles,
        surge_drag_scale=t.number("surge_drag_scale", 0.1, 10.0, default=1.0),
        net_buoyancy_n=t.number("net_buoyancy_n", -0.1 * w, 0.1 * w, default=0.0),
        fin_offset_rad=tuple(math.radians(x) for x in offsets),  # type: ignore[arg-type]
    )
    t.finish()
    return cfg


def load_chart_obstacles(path: Path | str) -> tuple[Obstacle, ...]:
    """Only the [[obstacles]] of a scenario file: the chart of known obstacles an autopilot plans around."""
    path = Path(path)
    return _obstacles(Table(read_toml_extending(path), path), path)


def load_scenario(path: Path | str = DEFAULT_SCENARIO) -> Scenario:
    """Read and validate a scenario file; every problem raises ConfigError naming the key and the file."""
    path = Path(path)
    root = Table(read_toml_extending(path), path)
    r = root.table("run")
    run = RunConfig(
        seed=r.integer("seed", 0, 2**63 - 1),
        time_limit_s=r.number("time_limit_s", 1.0, 1e6),
        step_s=r.number("step_s", 1e-4, 1.0),
    )
    r.finish()
    vehicle = _vehicle(root, path)
    c = root.table("current")
    current = CurrentConfig(
        speed_m_s=c.number("speed_m_s", 0.0, 5.0),
        direction_rad=math.radians(c.number("direction_deg", -360.0, 360.0)),
        gm_tau_s=c.number("gm_tau_s", 1e-3, 1e6),
        gm_sigma_m_s=c.number("gm_sigma_m_s", 0.0, 2.0),
    )
    c.finish()
    obstacles = _obstacles(root, path)
    dock = _dock(root, path, current, run.step_s)
    sensors = _sensors(root, path, run.step_s)
    lbl = _lbl(root, path, dock, sensors.dvl.water_depth_m)
    plant = _plant(root, path, vehicle)
    judge = _judge(root, path, run, vehicle.length_m, obstacles, sensors.dvl.water_depth_m)
    fn = root.table("fin_node")
    fin_node = FinNodeConfig(
        command_timeout_s=fn.number("command_timeout_s", run.step_s, 60.0),
        heartbeat_period_s=fn.number("heartbeat_period_s", 0.01, 60.0),
    )
    fn.finish()
    faults = _faults(root, path)
    root.finish()

    # Geometry checks: the vehicle must start clear of every obstacle and of the dock, and no obstacle may
    # cover the dock or its final approach (the 2 vehicle lengths in front of the entrance).
    half = vehicle.length_m / 2.0
    for i, ob in enumerate(obstacles):
        if ob.distance(vehicle.position_ned) < half + judge.hull_radius_m:
            raise ConfigError(path, f"obstacles[{i}]", "the vehicle starts inside or touching this obstacle")
        mouth = dock.mean_position_ned
        ahead = dock_to_ned([-2.0 * vehicle.length_m, 0.0, 0.0], mouth, dock.axis_heading_rad)
        if ob.segment_distance(ahead, mouth) < judge.platform_width_m:
            raise ConfigError(path, f"obstacles[{i}]", "this obstacle covers the dock or its entrance")
    start_dock = ned_to_dock(vehicle.position_ned, dock.mean_position_ned, dock.axis_heading_rad)
    if np.hypot(start_dock[0], start_dock[1]) < vehicle.length_m + judge.platform_length_m:
        raise ConfigError(path, "vehicle.north_m", "the vehicle starts on the dock")
    return Scenario(str(path), run, vehicle, current, obstacles, lbl, sensors, dock, judge, fin_node, plant, faults)
