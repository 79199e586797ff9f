"""``python -m enead.energy TRACE.csv``: SUMO's driving-cycle form in, Ene-D out."""

from __future__ import annotations

import json

import numpy as np
import pytest

from enead.energy.cycle import CycleFormatError, DrivingCycle, read_driving_cycle
from enead.energy.sumo import emissions_driving_cycle

from .conftest import run_cli


@pytest.fixture
def trace(tmp_path):
    path = tmp_path / "cycle.csv"
    rows = [(t, min(2.0 * t, 20.0), 2.0 if t < 10 else 0.0) for t in range(30)]
    path.write_text("".join(f"{t};{v};{a}\n" for t, v, a in rows))
    return path


@pytest.mark.sumo
def test_json_output_equals_sumo_on_the_same_file(trace):
    done = run_cli("-m", "enead.energy", str(trace), "--json")
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout)
    assert {
        "net_wh",
        "distance_km",
        "kwh_per_100km",
        "consumed_wh",
        "regenerated_wh",
    } <= result.keys()
    sumo_wh = float(emissions_driving_cycle(read_driving_cycle(trace)).sum())
    assert result["net_wh"] == pytest.approx(sumo_wh, rel=1e-5)
    assert result["distance_km"] == pytest.approx(sum(min(2.0 * t, 20.0) for t in range(30)) / 1e3)


def test_text_output_and_custom_params(trace, tmp_path):
    params = tmp_path / "heavy.yaml"
    params.write_text("mass_kg: 3660.0\n")
    light = json.loads(run_cli("-m", "enead.energy", str(trace), "--json").stdout)
    heavy = json.loads(
        run_cli("-m", "enead.energy", str(trace), "--params", str(params), "--json").stdout
    )
    assert heavy["net_wh"] > 1.5 * light["net_wh"]
    text = run_cli("-m", "enead.energy", str(trace))
    assert text.returncode == 0 and "kWh/100 km" in text.stdout


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("0;1\n1;x\n", "line 2: every field must be a number"),
        ("0;1\n1;2;3;4;5\n", "line 2: expected 2 fields"),
        ("0;1;0\n1;2\n", "line 2: expected 3 fields"),
        ("0;1\n0;2\n", "line 2: time 0.0 s does not increase"),
        ("# comment\n0;1\n1;-2\n", "line 3: negative speed"),
        ("time;speed;jerk\n0;1;0\n", "line 1: header 'time;speed;jerk'"),
        ("0;nan\n1;2\n", "line 1: NaN or infinite"),
        ("0;1\n", "at least 2 rows"),
    ],
)
def test_malformed_files_name_the_line(tmp_path, content, message):
    path = tmp_path / "bad.csv"
    path.write_text(content)
    with pytest.raises(CycleFormatError, match=message):
        read_driving_cycle(path)
    done = run_cli("-m", "enead.energy", str(path))
    assert done.returncode == 2 and message in done.stderr and "Traceback" not in done.stderr


def test_bad_params_file_names_the_key(trace, tmp_path):
    params = tmp_path / "typo.yaml"
    params.write_text("mass_kgs: 1000\n")
    done = run_cli("-m", "enead.energy", str(trace), "--params", str(params))
    assert done.returncode == 2
    assert "mass_kgs: unknown key" in done.stderr and "mass_kg" in done.stderr


def test_header_comma_and_computed_acceleration(tmp_path):
    path = tmp_path / "h.csv"
    path.write_text("time,speed\n0,10\n1,12\n2,12\n")
    cycle = read_driving_cycle(path)
    assert cycle.accel_mps2 is None
    speed, accel, dt, _ = cycle.steps()  # the first row only sets the initial speed
    np.testing.assert_allclose(speed, [12.0, 12.0])
    np.testing.assert_allclose(accel, [2.0, 0.0])
    np.testing.assert_allclose(dt, [1.0, 1.0])


def test_twenty_hertz_rows_use_their_own_step_length():
    cycle = DrivingCycle(
        time_s=np.arange(0, 2, 0.05), speed_mps=np.full(40, 20.0), accel_mps2=np.zeros(40)
    )
    energy = cycle.energy()
    assert energy.duration_s == pytest.approx(2.0)
    assert energy.distance_km == pytest.approx(0.04)


def test_a_standing_vehicle_prints_no_negative_zero(tmp_path):
    """Before, a trace at standstill printed "regenerated -0.000 Wh"."""
    path = tmp_path / "still.csv"
    path.write_text("0;0;0\n1;0;0\n2;0;0\n")
    done = run_cli("-m", "enead.energy", str(path))
    assert done.returncode == 0, done.stderr[-2000:]
    assert "regenerated    0.000 Wh" in done.stdout
    assert "-0.0" not in done.stdout
