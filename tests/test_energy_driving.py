"""Ene-D against SUMO itself: its emissionsDrivingCycle tool and a libsumo battery device."""

from __future__ import annotations

import subprocess
import textwrap

import numpy as np
import pytest

from enead.config import VehicleEnergyParams
from enead.energy.cycle import DrivingCycle
from enead.energy.driving import (
    driving_energy,
    heading_change_rad,
    step_energy_j,
    turning_energy_j,
)
from enead.energy.sumo import emissions_driving_cycle, vtype_xml
from enead.utils.sumo import sumo_binary

BUS = VehicleEnergyParams(  # the city bus of SUMO's docs (Models/Electric), far from defaults
    mass_kg=10000.0,
    front_surface_area_m2=5.0,
    air_drag_coefficient=0.6,
    rotating_mass_kg=100.0,
    radial_drag_coefficient=0.5,
    roll_drag_coefficient=0.01,
    constant_power_intake_w=100.0,
    propulsion_efficiency=0.9,
    recuperation_efficiency=0.9,
    battery_capacity_wh=2000.0,
)


def one_hertz(speeds, accels=None, slopes=None) -> DrivingCycle:
    speeds = np.asarray(speeds, dtype=float)
    return DrivingCycle(
        time_s=np.arange(len(speeds), dtype=float),
        speed_mps=speeds,
        accel_mps2=None if accels is None else np.asarray(accels, dtype=float),
        slope_deg=None if slopes is None else np.asarray(slopes, dtype=float),
    )


def mixed_trace(rng: np.random.Generator, n: int = 400) -> DrivingCycle:
    """Random accelerations within car limits, speeds kept in [0, 35] m/s."""
    accel = rng.uniform(-3.0, 2.5, n)
    speed = np.clip(10.0 + np.cumsum(accel), 0.0, 35.0)
    accel = np.diff(speed, prepend=10.0)
    return one_hertz(speed, accel, rng.uniform(-3.0, 3.0, n))


TRACES = {
    "constant_speeds": one_hertz([0.0, 0.05, 5.0, 15.0, 30.0], [0.0] * 5),
    "accelerating": one_hertz(np.arange(1.0, 26.0), np.ones(25)),
    "decelerating_with_recuperation": one_hertz(np.arange(30.0, 0.0, -2.0), np.full(15, -2.0)),
    "mixed_with_slope": mixed_trace(np.random.default_rng(7)),
}


@pytest.mark.sumo
@pytest.mark.parametrize("params", [VehicleEnergyParams(), BUS], ids=["kia_soul_ev", "bus"])
@pytest.mark.parametrize("name", sorted(TRACES))
def test_each_row_matches_emissions_driving_cycle(name, params):
    cycle = TRACES[name]
    sumo_wh_per_s = emissions_driving_cycle(cycle, params)  # one 1 s step per row
    ours = cycle.energy(params)
    assert ours.step_wh.shape == sumo_wh_per_s.shape
    # SUMO prints 6 significant digits
    np.testing.assert_allclose(ours.step_wh, sumo_wh_per_s, rtol=1e-5, atol=1e-5)
    assert ours.net_wh == pytest.approx(float(sumo_wh_per_s.sum()), rel=0.01)
    if name == "decelerating_with_recuperation":
        assert ours.regenerated_wh > 0.0 and np.all(ours.step_wh[1:] < 0.0)


@pytest.mark.sumo
def test_computed_acceleration_matches_sumo_compute_a():
    rng = np.random.default_rng(3)
    speeds = np.clip(np.cumsum(rng.uniform(-2.0, 2.0, 120)) + 15.0, 0.0, None)
    cycle = one_hertz(speeds)  # no acceleration column: SUMO's --compute-a
    ours = cycle.energy()
    np.testing.assert_allclose(ours.step_wh, emissions_driving_cycle(cycle), rtol=1e-5, atol=1e-5)
    assert ours.duration_s == pytest.approx(len(speeds) - 1)


NODES = """<nodes>
  <node id="a" x="0" y="0"/><node id="b" x="500" y="0"/>
  <node id="c" x="800" y="300"/><node id="d" x="800" y="4000"/>
</nodes>"""
EDGES = """<edges>
  <edge id="ab" from="a" to="b" numLanes="3" speed="30"/>
  <edge id="bc" from="b" to="c" numLanes="3" speed="30"
        shape="500,0 620,15 720,70 780,160 800,300"/>
  <edge id="cd" from="c" to="d" numLanes="3" speed="30"/>
</edges>"""


@pytest.mark.sumo
def test_matches_libsumo_battery_device_in_traffic(tmp_path):
    """A 20 Hz SUMO run with a battery-equipped ego in traffic, through a curve."""
    import libsumo

    from enead.utils.sumo import use_wheel_sumo_home

    (tmp_path / "n.nod.xml").write_text(NODES)
    (tmp_path / "n.edg.xml").write_text(EDGES)
    subprocess.run(
        [str(sumo_binary("netconvert")), "-n", "n.nod.xml", "-e", "n.edg.xml", "-o", "net.xml"],
        cwd=tmp_path,
        check=True,
        capture_output=True,
    )
    params = VehicleEnergyParams()
    routes = textwrap.dedent(f"""\
        <routes>
          <route id="r" edges="ab bc cd"/>
          {vtype_xml("ev", params, accel="2.6", decel="4.5", sigma="0.5")}
          <vType id="car" sigma="0.5" speedFactor="normc(1,0.2,0.5,1.5)"/>
          <flow id="traffic" type="car" route="r" begin="0" end="120" period="1.5"
                departLane="random" departSpeed="max"/>
          <vehicle id="ego" type="ev" route="r" depart="8" departLane="1"/>
        </routes>""")
    (tmp_path / "r.rou.xml").write_text(routes)
    use_wheel_sumo_home()
    speed, accel, drawn_wh_per_s, heading = [], [], [], []
    libsumo.start(
        [
            str(sumo_binary("sumo")),
            "-n",
            str(tmp_path / "net.xml"),
            "-r",
            str(tmp_path / "r.rou.xml"),
            "--step-length",
            "0.05",
            "--no-step-log",
            "--no-warnings",
            "--seed",
            "1",
        ]
    )
    try:
        while libsumo.simulation.getTime() < 110.0:
            libsumo.simulationStep()
            if "ego" not in libsumo.vehicle.getIDList():
                continue
            speed.append(libsumo.vehicle.getSpeed("ego"))
            accel.append(libsumo.vehicle.getAcceleration("ego"))
            drawn_wh_per_s.append(libsumo.vehicle.getElectricityConsumption("ego"))
            heading.append(libsumo.vehicle.getAngle("ego"))
            consumed = float(
                libsumo.vehicle.getParameter("ego", "device.battery.totalEnergyConsumed")
            )
            regenerated = float(
                libsumo.vehicle.getParameter("ego", "device.battery.totalEnergyRegenerated")
            )
    finally:
        libsumo.close()
    assert len(speed) > 1500 and max(speed) > 20.0 and min(accel) < -0.5
    turn = heading_change_rad(heading)
    assert np.count_nonzero(turn) > 50  # the curve exercises the radial-drag term
    ours = driving_energy(speed, accel, 0.05, params, heading_change_rad=turn)
    assert ours.net_wh == pytest.approx(consumed - regenerated, rel=0.01)
    assert ours.consumed_wh == pytest.approx(consumed, rel=0.01)
    assert ours.regenerated_wh == pytest.approx(regenerated, rel=0.01)
    # step by step, against the rate SUMO reports for each 0.05 s step
    np.testing.assert_allclose(ours.step_wh, np.asarray(drawn_wh_per_s) * 0.05, atol=0.01)


def test_standstill_draws_only_the_constant_power():
    energy = driving_energy(np.zeros(20), np.zeros(20), 0.5)
    assert energy.net_wh == pytest.approx(100.0 * 10.0 / 3600.0)
    assert energy.distance_km == 0.0 and np.isnan(energy.kwh_per_100km)


def test_accelerate_then_brake_loses_energy_to_both_efficiencies():
    params = VehicleEnergyParams(
        air_drag_coefficient=0.0, roll_drag_coefficient=0.0, constant_power_intake_w=0.0
    )
    up = step_energy_j([10.0], [10.0], [1.0], params)[0]  # 0 -> 10 m/s in one step
    down = step_energy_j([0.0], [-10.0], [1.0], params)[0]  # 10 -> 0 m/s
    kinetic = 0.5 * (params.mass_kg + params.rotating_mass_kg) * 100.0
    assert up == pytest.approx(kinetic / params.propulsion_efficiency)
    assert down == pytest.approx(-kinetic * params.recuperation_efficiency)


@pytest.mark.parametrize(
    ("speed", "accel", "dt", "message"),
    [
        ([1.0, -2.0], [0.0, 0.0], 0.05, "speed_mps[1] = -2.0 is negative"),
        ([1.0, np.nan], [0.0, 0.0], 0.05, "speed_mps[1] is nan"),
        ([1.0, 2.0], [0.0, np.inf], 0.05, "accel_mps2[1] is inf"),
        ([1.0, 2.0], [0.0, 0.0], 0.0, "dt_s[0] = 0.0"),
    ],
)
def test_bad_traces_name_the_sample(speed, accel, dt, message):
    with pytest.raises(ValueError, match=message.replace("[", r"\[").replace("]", r"\]")):
        driving_energy(speed, accel, dt)


def test_turning_energy_is_the_difference_of_two_vectorised_steps():
    params, rng = VehicleEnergyParams(), np.random.default_rng(0)
    for _ in range(300):
        v, a = float(rng.uniform(0.0, 35.0)), float(rng.uniform(-4.0, 3.0))
        turns = rng.uniform(-0.2, 0.2, 2) * (rng.random(2) > 0.2)  # some steps do not turn
        vectorised = step_energy_j(
            np.full(2, v), np.full(2, a), 0.05, params, heading_change_rad=turns
        )
        expected = float(vectorised[0] - vectorised[1])
        got = turning_energy_j(v, a, 0.05, params, float(turns[0]), float(turns[1]))
        assert got == pytest.approx(expected, abs=1e-9)
