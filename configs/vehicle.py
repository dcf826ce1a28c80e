"""Load and validate a vehicle data file (configs/vehicles/*.toml) into SI units and radians."""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from configs.schema import CONFIG_DIR, ConfigError, Table, read_toml

DEFAULT_VEHICLE = CONFIG_DIR / "vehicles" / "nps_auv.toml"

DOF = "XYZKMN"
VELOCITIES = ("u", "v", "w", "p", "q", "r")
ACCELERATIONS = tuple(f"{s}dot" for s in VELOCITIES)
ANGULAR = {"p", "q", "r", "pdot", "qdot", "rdot"}
INPUTS = ("dr", "ds", "db2", "eps")
TERM_VOCABULARY = set(VELOCITIES) | set(INPUTS)

# The full Healey & Lienard (1993) set: a data file must give every one of these, and nothing else.
REQUIRED_ADDED_MASS = (
    "Xudot Yvdot Ypdot Yrdot Zwdot Zqdot Kvdot Kpdot Krdot Mwdot Mqdot Nvdot Npdot Nrdot".split()
)
REQUIRED_HYDRO = {
    "X": "Xpp Xqq Xrr Xpr Xwq Xvp Xvr Xvv Xww Xqds Xqdb2 Xrdr Xvdr Xwds Xwdb2 Xdsds Xdrdr Xqdsn Xwdsn Xdsdsn",
    "Y": "Ypq Yqr Yp Yr Yvq Ywp Ywr Yv Yvw Ydr",
    "Z": "Zpp Zpr Zrr Zq Zvp Zvr Zw Zvv Zds Zdb2 Zqn Zwn Zdsn",
    "K": "Kpq Kqr Kp Kr Kvq Kwp Kwr Kv Kvw Kdb2 Kpn Kprop",
    "M": "Mpp Mpr Mrr Muq Mvp Mvr Muw Mvv Mds Mdb2 Mqn Mwn Mdsn",
    "N": "Npq Nqr Np Nr Nvq Nwp Nwr Nv Nvw Ndr Nprop",
}


@dataclass(frozen=True)
class Derivative:
    """One nondimensional hydrodynamic derivative: value * r_k * product(terms) with r_k = rho L^k / 2."""

    name: str
    value: float
    scale_k: int
    terms: tuple[str, ...]

    @property
    def dof(self) -> int:
        """Index 0..5 of the force or moment (X Y Z K M N) it contributes to."""
        return DOF.index(self.name[0])


def scale_rule(name: str, terms: tuple[str, ...]) -> int:
    """Prime-system exponent k of r_k: 2 (force) or 3 (moment), plus the number of angular factors, plus 1
    for an acceleration (added mass: a force is rho L^3 times an acceleration)."""
    base = 2 if name[0] in "XYZ" else 3
    return base + sum(1 for t in terms if t in ANGULAR) + sum(1 for t in terms if t.endswith("dot"))


@dataclass(frozen=True)
class VehicleConfig:
    """The vehicle data set in SI units; derivatives stay nondimensional, `dim()` scales them."""

    path: str
    name: str
    length_m: float
    weight_n: float
    buoyancy_n: float
    g_m_s2: float
    rho_kg_m3: float
    r_g_m: tuple[float, float, float]
    r_b_m: tuple[float, float, float]
    inertia: tuple[float, ...]  # ixx iyy izz ixy iyz ixz
    fin_max_rad: float
    fin_rate_rad_s: float
    fin_lag_s: float
    prop_max_rpm: float
    prop_lag_s: float
    prop_rate_rpm_s: float
    prop_cd0: float
    prop_advance_k_m: float
    prop_ct_coeff: float
    prop_min_advance_speed_m_s: float
    cf_cdy: float
    cf_cdz: float
    cf_height_m: float
    cf_width_m: float
    cf_strips: int
    added_mass: dict[str, Derivative] = field(repr=False)
    hydro: dict[str, Derivative] = field(repr=False)
    # factor on the hull's |u| u surge drag in the propeller-hull surge force (1 for a vehicle file; the
    # simulator's plant deviations set it, configs.scenario.PlantConfig)
    surge_drag_scale: float = 1.0
    # [surface]: heave damping while breaching, share of critical (sitl.vehicle.dynamics)
    surface_heave_damping_ratio: float = 0.2

    @property
    def mass_kg(self) -> float:
        return self.weight_n / self.g_m_s2

    def r(self, k: int) -> float:
        """Prime scaling factor r_k = rho L^k / 2."""
        return 0.5 * self.rho_kg_m3 * self.length_m**k

    def dim(self, name: str) -> float:
        """Dimensional coefficient value * r_k of a derivative (hydrodynamic or added mass)."""
        d = self.hydro.get(name) or self.added_mass[name]
        return d.value * self.r(d.scale_k)

    def inertia_matrix(self) -> np.ndarray:
        """I_g about the body origin, with the data set's products of inertia (Fossen's sign convention)."""
        ix, iy, iz, ixy, iyz, ixz = self.inertia
        return np.array([[ix, -ixy, -ixz], [-ixy, iy, -iyz], [-ixz, -iyz, iz]])

    def rigid_body_mass_matrix(self) -> np.ndarray:
        """M_RB = [[m I, -m S(r_G)], [m S(r_G), I_g]] (Fossen 2011, eq. 3.44)."""
        m = self.mass_kg
        s = skew(np.array(self.r_g_m))
        return np.block([[m * np.eye(3), -m * s], [m * s, self.inertia_matrix()]])

    def added_mass_matrix(self) -> np.ndarray:
        """M_A, with M_A[i, j] = -X_{j dot} r_k for the derivative of force i with acceleration j."""
        ma = np.zeros((6, 6))
        for d in self.added_mass.values():
            ma[d.dof, ACCELERATIONS.index(d.terms[0])] = -d.value * self.r(d.scale_k)
        return ma

    def mass_matrix(self) -> np.ndarray:
        """M = M_RB + M_A of eq. (2)."""
        m: np.ndarray = self.rigid_body_mass_matrix() + self.added_mass_matrix()
        return m

    def propeller_rpm_for_speed(self, u_m_s: float) -> float:
        """Propeller speed that holds u on a straight run: u0 = k n[rad/s]."""
        return u_m_s / self.prop_advance_k_m * 60.0 / (2.0 * np.pi)

    def with_scaled_derivatives(self, factors: dict[str, float]) -> VehicleConfig:
        """A copy whose named derivatives are multiplied by the given factors (model uncertainty studies)."""
        unknown = set(factors) - set(self.hydro) - set(self.added_mass)
        if unknown:
            raise KeyError(f"unknown derivatives: {sorted(unknown)}")

        def scaled(table: dict[str, Derivative]) -> dict[str, Derivative]:
            return {n: replace(d, value=d.value * factors.get(n, 1.0)) for n, d in table.items()}

        return replace(self, added_mass=scaled(self.added_mass), hydro=scaled(self.hydro))


def skew(a: np.ndarray) -> np.ndarray:
    """S(a) with S(a) b = a x b."""
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def _xyz(v: list[float]) -> tuple[float, float, float]:
    return (v[0], v[1], v[2])


def _derivative(tab: Table, name: str, section: str, vocabulary: set[str]) -> Derivative:
    entry = tab.table(name)
    value = entry.number("value", -1.0, 1.0)
    scale = entry.string("scale", ("r2", "r3", "r4", "r5"))
    terms = tuple(entry.string("terms").split())
    entry.finish()
    key = entry.prefix
    if name[0] != section:
        raise ConfigError(tab.path, key, f"a derivative of {name[0]} does not belong in {section}")
    bad = [t for t in terms if t not in vocabulary]
    if not terms or bad:
        raise ConfigError(tab.path, key + ".terms", f"unknown term(s) {bad or terms}; allowed: {sorted(vocabulary)}")
    k = int(scale[1])
    if k != scale_rule(name, terms):
        raise ConfigError(tab.path, key + ".scale",
                          f"{scale} breaks the prime-system rule, expected r{scale_rule(name, terms)}")
    return Derivative(name, value, k, terms)


def _exact_names(tab: Table, required: list[str]) -> None:
    names = set(tab.names())
    missing = [n for n in required if n not in names]
    if missing:
        raise ConfigError(tab.path, tab.key(missing[0]), "missing")
    extra = sorted(names - set(required))
    if extra:
        raise ConfigError(tab.path, tab.key(extra[0]), "unknown key (misspelt?)")


def load_vehicle(path: Path | str = DEFAULT_VEHICLE) -> VehicleConfig:
    """Read and validate a vehicle file; every problem raises ConfigError naming the key and the file."""
    path = Path(path)
    root = Table(read_toml(path), path)
    veh = root.table("vehicle")
    inertia = veh.table("inertia")
    inert = tuple(inertia.number(k, 0.0, 1e7) for k in ("ixx", "iyy", "izz")) + tuple(
        inertia.number(k, -1e6, 1e6) for k in ("ixy", "iyz", "ixz")
    )
    inertia.finish()
    fins = root.table("fins")
    prop = root.table("propeller")
    cf = root.table("crossflow")
    srf = root.table("surface")
    am = root.table("added_mass")
    _exact_names(am, REQUIRED_ADDED_MASS)
    added = {n: _derivative(am, n, n[0], set(ACCELERATIONS)) for n in REQUIRED_ADDED_MASS}
    hyd = root.table("hydrodynamics")
    hydro: dict[str, Derivative] = {}
    for section, names in REQUIRED_HYDRO.items():
        sec = hyd.table(section)
        _exact_names(sec, names.split())
        hydro.update({n: _derivative(sec, n, section, TERM_VOCABULARY) for n in names.split()})
    hyd.finish()
    cfg = VehicleConfig(
        path=str(path),
        name=veh.string("name"),
        length_m=veh.number("length_m", 0.1, 100.0),
        weight_n=veh.number("weight_n", 1.0, 1e8),
        buoyancy_n=veh.number("buoyancy_n", 1.0, 1e8),
        g_m_s2=veh.number("g_m_s2", 9.7, 9.9),
        rho_kg_m3=veh.number("rho_kg_m3", 990.0, 1050.0),
        r_g_m=_xyz(veh.vector("cg_m", 3, -10.0, 10.0)),
        r_b_m=_xyz(veh.vector("cb_m", 3, -10.0, 10.0)),
        inertia=inert,
        fin_max_rad=np.radians(fins.number("max_deg", 1.0, 45.0)),
        fin_rate_rad_s=np.radians(fins.number("rate_limit_deg_s", 1.0, 500.0)),
        fin_lag_s=fins.number("lag_s", 0.001, 5.0),
        prop_max_rpm=prop.number("max_rpm", 1.0, 1e5),
        prop_lag_s=prop.number("lag_s", 0.001, 10.0),
        prop_rate_rpm_s=prop.number("rate_limit_rpm_s", 1.0, 1e6),
        prop_cd0=prop.number("cd0", 0.0, 1.0),
        prop_advance_k_m=prop.number("advance_k_m", 1e-4, 1.0),
        prop_ct_coeff=prop.number("ct_coeff", 0.0, 1.0),
        prop_min_advance_speed_m_s=prop.number("min_advance_speed_m_s", 0.001, 1.0),
        cf_cdy=cf.number("cdy", 0.0, 5.0),
        cf_cdz=cf.number("cdz", 0.0, 5.0),
        cf_height_m=cf.number("height_m", 0.0, 20.0),
        cf_width_m=cf.number("width_m", 0.0, 20.0),
        cf_strips=cf.integer("strips", 2, 1000),
        surface_heave_damping_ratio=srf.number("heave_damping_ratio", 0.0, 2.0),
        added_mass=added,
        hydro=hydro,
    )
    for t in (veh, fins, prop, cf, srf, root):
        t.finish()
    return cfg
