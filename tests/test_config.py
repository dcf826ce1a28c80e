"""The vehicle file loads, and every kind of bad entry is an error that names the key and the file."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from configs.schema import ConfigError
from configs.vehicle import DEFAULT_VEHICLE, load_vehicle


def test_loads_the_whole_data_set(vehicle):
    assert vehicle.name.startswith("NPS AUV")
    assert vehicle.mass_kg == pytest.approx(5443.43, abs=0.01)
    assert len(vehicle.hydro) == 79 and len(vehicle.added_mass) == 14
    assert vehicle.r(3) == pytest.approx(76299.46, rel=1e-6)
    assert vehicle.dim("Nrdot") == pytest.approx(-3.4e-3 * 2143251.9, rel=1e-6)
    assert vehicle.fin_max_rad == pytest.approx(np.radians(20.0))
    assert vehicle.propeller_rpm_for_speed(1.6336) == pytest.approx(1300.0, rel=1e-4)
    m = vehicle.mass_matrix()
    np.testing.assert_allclose(m, m.T, atol=1e-9)  # symmetric added mass in this data set
    assert np.all(np.linalg.eigvalsh(m) > 0)


def write_variant(tmp_path: Path, old: str, new: str) -> Path:
    text = DEFAULT_VEHICLE.read_text()
    assert re.search(old, text, flags=re.M), old
    p = tmp_path / "vehicle.toml"
    p.write_text(re.sub(old, new, text, count=1, flags=re.M))
    return p


@pytest.mark.parametrize(
    "old, new, key, problem",
    [
        (r"^length_m = 5.3", "", "vehicle.length_m", "missing"),
        (r"^length_m = 5.3", "length_m = -5.3", "vehicle.length_m", "out of range"),
        (r"^max_deg = 20.0", "max_dg = 20.0", "fins.max_deg", "missing"),
        (r"^lag_s = 0.1 ", "lag_s = 0.1\nlags = 2 ", "fins.lags", "unknown key"),
        (r"^Yv = ", "Yvv = ", "hydrodynamics.Y.Yv", "missing"),
        (r"^Nprop = .*$", "", "hydrodynamics.N.Nprop", "missing"),
        (r'^Nv = \{ value = -7.4e-3, scale = "r3"', 'Nv = { value = -7.4e-3, scale = "r4"', "hydrodynamics.N.Nv.scale",
         "prime-system rule"),
        (r'^Ydr = \{ value = 2.7e-2', 'Ydr = { value = 27', "hydrodynamics.Y.Ydr.value", "out of range"),
        (r'terms = "u v" \}', 'terms = "u vv" }', ".terms", "unknown term"),
        (r"^rho_kg_m3 = 1025.0", 'rho_kg_m3 = "salty"', "vehicle.rho_kg_m3", "expected a number"),
        (r"^cg_m = .*$", "cg_m = [0.0, 0.061]", "vehicle.cg_m", "list of 3"),
        (r"^strips = 20", "strips = 2.5", "crossflow.strips", "integer"),
        (r"^\[propeller\]", "[propeller", "<file>", "not valid TOML"),
    ],
)
def test_bad_entries_name_key_and_file(tmp_path, old, new, key, problem):
    path = write_variant(tmp_path, old, new)
    with pytest.raises(ConfigError) as err:
        load_vehicle(path)
    msg = str(err.value)
    assert str(path) in msg and key in msg and problem in msg, msg


def test_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="file not found"):
        load_vehicle(tmp_path / "nope.toml")


def test_scaled_copy_for_uncertainty_studies(vehicle):
    v2 = vehicle.with_scaled_derivatives({"Yv": 1.2, "Nrdot": 0.8})
    assert v2.dim("Yv") == pytest.approx(1.2 * vehicle.dim("Yv"))
    assert v2.dim("Nrdot") == pytest.approx(0.8 * vehicle.dim("Nrdot"))
    assert vehicle.dim("Yv") == pytest.approx(-0.1 * vehicle.r(2))  # original untouched
    with pytest.raises(KeyError):
        vehicle.with_scaled_derivatives({"Yq": 2.0})


def test_config_error_survives_pickling():
    """A worker process (sweeps, campaigns) that meets a broken file sends the ConfigError back whole."""
    import pickle

    err = ConfigError("configs/x.toml", "mission.cruise_rpm", "must be in [0, 1500]")
    back = pickle.loads(pickle.dumps(err))
    assert type(back) is ConfigError and str(back) == str(err)
    assert (back.path, back.key, back.problem) == (err.path, err.key, err.problem)
