"""The kinematic-ego world against SUMO's sublane model and shapely (independent references)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import shapely
from omegaconf import OmegaConf

from enead.config import VehicleEnergyParams, config_dir, validate_node
from enead.decision.env import KEEP, LEFT, DrivingEnv
from enead.world.config import WorldConfig
from enead.world.geometry import box_corners, first_contact
from enead.world.kinematic_ego import KinematicEgoSimulation, lateral_step
from enead.world.scenario import ScenarioSpec
from enead.world.sim import EGO_ID, EGO_SIZE_M, HighwaySimulation

from .test_decision_env import action
from .test_world import scenario as world_scenario


@pytest.fixture(scope="module")
def world() -> WorldConfig:
    config = validate_node(
        OmegaConf.load(config_dir() / "world" / "highway.yaml"), WorldConfig, "world"
    )
    # the policy-driven env's sublane resolution: one sublane per lane
    return dataclasses.replace(config, lateral_resolution_m=config.road.lane_width_m)


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("cache")


def scenario(density: float) -> ScenarioSpec:
    return world_scenario(density, lanes=4, seed=3)


def lateral_m(sim, world) -> float:
    ego = sim.ego_state()
    return ego.lane * world.road.lane_width_m + ego.lateral_offset_m


@pytest.mark.sumo
@pytest.mark.parametrize("shift_m", [3.75, 0.5, -0.3])  # a lane change, steering offsets
def test_lateral_motion_is_sumos_sublane_motion(world, cache, shift_m):
    """SUMO's sublane model (SL2015) moving the ego to a new lateral target, frame by frame,
    against lateral_step from the same start."""
    with HighwaySimulation(
        world, scenario(4.0), VehicleEnergyParams(), cache, ego_control="policy"
    ) as sim:
        start = lateral_m(sim, world)
        sumo_trace = []
        for _ in range(100):
            sim.apply_ego_control(0.0, lateral_target_m=start + shift_m)
            sim.step()
            sumo_trace.append(lateral_m(sim, world) - start)
    position, speed, ours = 0.0, 0.0, []
    for _ in range(100):
        position, speed = lateral_step(position, speed, shift_m, world.step_s)
        ours.append(position)
    assert sumo_trace[-1] == pytest.approx(shift_m, abs=1e-9)  # SUMO got there
    np.testing.assert_allclose(ours, sumo_trace, atol=1e-9)


def test_lateral_step_turns_back_when_the_target_does():
    position, speed = 0.0, 0.0
    for _ in range(20):
        position, speed = lateral_step(position, speed, 3.0, 0.05)
    assert speed > 0.0
    for _ in range(200):
        position, speed = lateral_step(position, speed, -1.0, 0.05)
        assert abs(speed) <= 2.0 + 1e-12
    assert position == pytest.approx(-1.0) and speed == pytest.approx(0.0)


def test_first_contact_agrees_with_shapely_on_random_rectangles():
    rng = np.random.default_rng(0)
    found = 0
    for _ in range(400):
        n = 3
        centre = rng.uniform(-10.0, 10.0, (n, 2))
        heading = rng.uniform(-0.4, 0.4, n)
        length, width = rng.uniform(3.0, 12.0, n), rng.uniform(1.6, 2.6, n)
        ego_heading = float(rng.uniform(-0.3, 0.3))
        ego = shapely.Polygon(box_corners(np.zeros(2), np.array(ego_heading), 4.2, 1.8))
        touching = [
            ego.intersects(shapely.Polygon(c)) for c in box_corners(centre, heading, length, width)
        ]
        expected = touching.index(True) if any(touching) else -1
        got = first_contact(np.zeros(2), ego_heading, 4.2, 1.8, centre, heading, length, width)
        assert got == expected
        found += expected >= 0
    assert 50 < found < 350  # both answers were exercised


def test_first_contact_counts_touching_edges_and_not_a_gap():
    centre = np.array([[4.2, 0.0]])  # bumper to bumper, both 4.2 m long
    args = (np.zeros(1), np.array([4.2]), np.array([1.8]))
    assert first_contact(np.zeros(2), 0.0, 4.2, 1.8, centre, *args) == 0
    assert first_contact(np.zeros(2), 0.0, 4.2, 1.8, centre + [0.01, 0.0], *args) == -1
    beside = np.array([[0.0, 1.8]])  # side by side, 1.8 m wide
    assert first_contact(np.zeros(2), 0.0, 4.2, 1.8, beside, *args) == 0
    assert first_contact(np.zeros(2), 0.0, 4.2, 1.8, beside + [0.0, 0.01], *args) == -1


@pytest.mark.sumo
@pytest.mark.parametrize("lane_switch", ["body", "centre"])
def test_sumo_moves_the_ego_across_when_its_body_enters_the_lane(world, cache, lane_switch):
    """No sublane model: SUMO holds the ego on one lane and moves it across once its body
    overlaps the lane it moves into (``centre``: at the centre crossing); the ego's own lane
    is its centre's throughout, and its speed follows the policy's acceleration."""
    width = world.road.lane_width_m
    body_enters = (width - EGO_SIZE_M[1]) / 2.0
    with KinematicEgoSimulation(world, scenario(4.0), VehicleEnergyParams(), cache) as sim:
        sim.lane_switch = lane_switch
        start_lane = sim.ego_state().lane
        start_speed = sim.ego_state().speed_mps
        switch_at = body_enters if lane_switch == "body" else width / 2
        for frame in range(100):
            sim.apply_ego_control(0.5, lateral_target_m=(start_lane + 1) * width)
            sim.step()
            ego = sim.ego_state()
            sumo_lane = sim.libsumo.vehicle.getLaneIndex(EGO_ID)
            offset = sim.lateral_m - start_lane * width
            assert sumo_lane == start_lane + (offset > switch_at), frame
            assert ego.lane == start_lane + (offset > width / 2)
            assert ego.lateral_offset_m == pytest.approx(sim.lateral_m - ego.lane * width)
        assert sim.lateral_m == pytest.approx((start_lane + 1) * width)
        assert ego.speed_mps - start_speed == pytest.approx(100 * 0.5 * world.step_s, abs=1e-6)
        assert not sim.ego_collided()


@pytest.mark.sumo
@pytest.mark.parametrize("lane_switch", ["body", "centre"])
def test_a_side_contact_is_found_when_the_bodies_meet(world, cache, lane_switch):
    """The widest vehicle type kept alongside in the next lane; the ego steers into it. The
    contact is registered in the frame the footprints meet: not earlier (SUMO, holding the
    ego on the truck's lane once its body enters it, would see them overlap along the lane),
    not later (SUMO, holding it on its own lane until the centre crosses, would miss it)."""
    with KinematicEgoSimulation(world, scenario(4.0), VehicleEnergyParams(), cache) as sim:
        sim.lane_switch = lane_switch
        vehicle = sim.libsumo.vehicle
        ego = sim.ego_state()
        side_lane = ego.lane + 1
        widest = max(
            (t for types in sim._types.values() for t in types), key=lambda t: t.size_lwh[1]
        )
        assert (EGO_SIZE_M[1] + widest.size_lwh[1]) / 2.0 > world.road.lane_width_m / 2.0
        sim.add(side_lane, vehicle.getLanePosition(EGO_ID) + widest.size_lwh[0] / 2.0, widest)
        sim.step()
        side = next(v for v, t in sim.vehicles.items() if t is widest)
        vehicle.setSpeedMode(side, 0)
        vehicle.setLaneChangeMode(side, 0)
        width = world.road.lane_width_m
        contact = None
        for _ in range(60):
            vehicle.setSpeed(side, vehicle.getSpeed(EGO_ID))
            sim.apply_ego_control(0.0, lateral_target_m=side_lane * width)
            sim.step()
            if sim.ego_collided():
                contact = sim.ego_collision()
                break
        assert contact is not None
        assert contact["found_by"] == "footprints" and contact["type"] == "side"
        assert contact["ego"] == "collider"
        # the bodies met in this frame: the centres' lateral gap within one frame's motion of
        # the half widths, the ego's centre still in its own lane
        gap = side_lane * width + vehicle.getLateralLanePosition(side) - sim.lateral_m
        half_widths = (EGO_SIZE_M[1] + vehicle.getWidth(side)) / 2.0
        assert half_widths - 2.0 * world.step_s <= gap <= half_widths
        assert sim.ego_state().lane == ego.lane


@pytest.mark.sumo
def test_the_env_drives_the_kinematic_world(tmp_path):
    """The same env and actions; the lane change lands one lane over, as in the sublane world."""
    env = DrivingEnv(
        {
            "routes": {"count": 10, "duration_s": 8.0},
            "perception": {"mode": "ground_truth"},
            "lateral_model": "kinematic",
        },
        cache_dir=tmp_path,
    )
    try:
        env.reset(seed=0, options={"route": 0})
        start = env.backend.ego().lane
        env.step(action(LEFT))
        for _ in range(60):
            observation, reward, terminated, truncated, info = env.step(action(KEEP))
            assert np.isfinite(observation["observation"]).all() and math.isfinite(reward)
        assert env.backend.ego().lane == start + 1
        assert abs(env.backend.ego().lateral_offset_m) < 1e-9
    finally:
        env.close()


@pytest.mark.sumo
def test_a_lane_change_costs_the_battery_what_sumos_sublane_world_charges(world, cache):
    """SUMO's battery device charges radial drag from the heading change per step: the
    sublane world's ego turns while it changes lanes. Its extra energy over a lane change at
    constant speed against the kinematic world's, which adds the turning SUMO does not see."""

    def drive(simulation, shift_m: float) -> float:
        with simulation as sim:
            start = lateral_m(sim, world)
            consumed, regenerated = sim.battery_energy_wh()
            for frame in range(120):
                sim.apply_ego_control(0.0, lateral_target_m=start + (shift_m if frame else 0.0))
                sim.step()
            after = sim.battery_energy_wh()
        return (after[0] - consumed) - (after[1] - regenerated)

    width = world.road.lane_width_m
    energy = VehicleEnergyParams()
    sublane = [
        drive(HighwaySimulation(world, scenario(4.0), energy, cache, ego_control="policy"), s)
        for s in (0.0, width)
    ]
    kinematic = [
        drive(KinematicEgoSimulation(world, scenario(4.0), energy, cache), s) for s in (0.0, width)
    ]
    assert sublane[1] - sublane[0] > 0.05 * sublane[0]  # SUMO charges the lane change
    assert kinematic[0] == pytest.approx(sublane[0], rel=0.01)
    assert kinematic[1] - kinematic[0] == pytest.approx(sublane[1] - sublane[0], rel=0.05)
