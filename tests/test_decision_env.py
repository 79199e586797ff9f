"""The parameterized-action driving environment on SUMO, against SUMO's own answers."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import enead.decision  # noqa: F401  (registers the ids)
from enead.decision.env import KEEP, LEFT, RIGHT, DrivingEnv
from enead.decision.observation import EGO_FEATURES, SLOTS, VEHICLE_FEATURES
from enead.perception.emulator import ground_truth
from enead.world.clip import snapshot
from enead.world.scenario import draw_scenarios
from enead.world.sim import EGO_ID

pytestmark = pytest.mark.sumo

ROUTES = {"count": 10, "duration_s": 8.0}


def action(lane: int = KEEP, accel: float = 0.0, steer: float = 0.0) -> dict:
    params = np.zeros((3, 2), dtype=np.float32)
    params[lane] = (steer, accel)
    return {"lane": lane, "params": params}


@pytest.fixture
def truth_env(tmp_path):
    env = DrivingEnv({"routes": ROUTES, "perception": {"mode": "ground_truth"}}, cache_dir=tmp_path)
    yield env
    env.close()


def drive_route(env, route: int = 0) -> dict:
    """Keep the lane to the route's end; the episode's record."""
    env.reset(seed=0, options={"route": route})
    while True:
        _, _, terminated, truncated, info = env.step(action())
        if terminated or truncated:
            return info["episode"]


def slot(observation: np.ndarray, name: str, feature: str) -> float:
    start = len(EGO_FEATURES) + SLOTS.index(name) * len(VEHICLE_FEATURES)
    return float(observation[start + VEHICLE_FEATURES.index(feature)])


def test_gymnasium_check_env_passes(tmp_path):
    env = DrivingEnv({"routes": ROUTES}, cache_dir=tmp_path)
    try:
        check_env(env, skip_render_check=True)
    finally:
        env.close()


def test_registered_id_makes_the_sumo_env(tmp_path):
    env = gym.make("enead/Driving-v0", cache_dir=tmp_path)
    try:
        assert env.unwrapped.settings.backend == "sumo"
        observation, _ = env.reset(seed=0)
        assert env.observation_space.contains(observation)
    finally:
        env.close()


def test_unknown_backend_and_bad_actions_are_named(tmp_path, truth_env):
    with pytest.raises(ValueError, match="backend.*allowed|choices|sumo"):
        DrivingEnv({"backend": "carla", "routes": ROUTES}, cache_dir=tmp_path)
    truth_env.reset(seed=0)
    with pytest.raises(ValueError, match="lane = 7"):
        truth_env.step({"lane": 7, "params": np.zeros((3, 2), np.float32)})
    bad = action()
    bad["params"][1, 1] = np.nan
    with pytest.raises(ValueError, match="not finite"):
        truth_env.step(bad)


def test_front_gap_and_speed_agree_with_sumos_leader(tmp_path):
    truth_env = DrivingEnv(
        {"routes": {**ROUTES, "bands": ["high"]}, "perception": {"mode": "ground_truth"}},
        cache_dir=tmp_path,
    )
    truth_env.reset(seed=1, options={"route": 0})
    sumo = truth_env.backend.sim.libsumo
    checked = 0
    for _ in range(100):
        observation, *_ = truth_env.step(action())
        leader = sumo.vehicle.getLeader(EGO_ID, 45.0)
        if not leader or not leader[0]:
            continue
        leader_id, distance = leader
        # SUMO's distance runs from the ego's front plus its minGap to the leader's back
        gap = distance + sumo.vehicle.getMinGap(EGO_ID)
        if gap > 40.0:  # the sensor sees centres up to 50 m away
            continue
        relative = sumo.vehicle.getSpeed(leader_id) - sumo.vehicle.getSpeed(EGO_ID)
        assert slot(observation["observation"], "own_front", "gap") * 50.0 == pytest.approx(
            gap, abs=0.35
        )
        assert slot(observation["observation"], "own_front", "relative_speed") * 10.0 == (
            pytest.approx(relative, abs=0.05)
        )
        checked += 1
    truth_env.close()
    assert checked > 50


def test_a_lane_change_moves_one_lane_and_edges_are_masked(truth_env):
    observation, _ = truth_env.reset(seed=0, options={"route": 0})
    lanes = truth_env._episode.route.lanes
    start = truth_env.backend.ego().lane
    _, _, _, _, info = truth_env.step(action(LEFT))
    assert not info["masked_action"]
    mask_during = truth_env.action_mask()
    assert mask_during[LEFT] == 0 and mask_during[RIGHT] == 0  # not settled yet
    for _ in range(80):  # 4 s
        observation, *_ = truth_env.step(action())
    assert truth_env.backend.ego().lane == start + 1
    assert observation["action_mask"][KEEP] == 1
    # drive to the leftmost lane; another change left is then masked and kept
    for _ in range(lanes):
        for _ in range(80):
            observation, *_ = truth_env.step(action(LEFT if _ == 0 else KEEP))
    assert truth_env.backend.ego().lane == lanes - 1
    assert observation["action_mask"][LEFT] == 0
    _, _, _, _, info = truth_env.step(action(LEFT))
    assert info["masked_action"] is True


def dense_truth_env(cache_dir, min_gap_factor: float | None) -> DrivingEnv:
    """High-density test routes on ground truth, SUMO counting collisions by the factor."""
    import dataclasses

    from enead.config import compose_groups

    _, shared = compose_groups("world", "energy", "perception", "device")
    return DrivingEnv(
        {
            "routes": {**ROUTES, "bands": ["high"], "duration_s": 30.0},
            "perception": {"mode": "ground_truth"},
        },
        world=dataclasses.replace(shared["world"], collision_min_gap_factor=min_gap_factor),
        energy=shared["energy"],
        zoo=shared["perception"],
        device=shared["device"],
        cache_dir=cache_dir,
    )


@pytest.mark.parametrize("min_gap_factor", [None, 0.0])
def test_collision_terminates_and_the_episode_reports_it(tmp_path, min_gap_factor):
    """Full throttle into dense traffic. SUMO registers a collision once the follower's gap
    falls below its minGap (2.5 m for the ego) by default, at contact with factor 0."""
    env = dense_truth_env(tmp_path, min_gap_factor)
    try:
        env.reset(seed=0)
        for _ in range(600):
            _, reward, terminated, truncated, info = env.step(action(accel=1.0))
            if terminated or truncated:
                break
        assert terminated and not truncated
        assert info["rewards"]["collision"] == -1.0 and reward < -5.0
        assert info["episode"]["collided"] and info["episode"]["collisions"] == 1
        # SUMO's own record: full throttle in its lane, the ego drove into its leader's back
        collision = info["episode"]["collision"]
        assert collision["ego"] == "collider" and collision["type"] == "collision", collision
        assert collision["lane_decision"] == "keep" and not collision["ego_changing_lane"]
        assert collision["ego_speed_mps"] > collision["other_speed_mps"]
        assert collision["other_class"] in env.world.classes
        if min_gap_factor is None:
            assert 0.0 <= collision["bumper_gap_m"] < 2.5  # inside minGap, before contact
        else:
            assert collision["bumper_gap_m"] <= 0.0  # bumpers met
    finally:
        env.close()


def test_a_near_miss_is_where_sumos_default_rule_registers_a_collision(tmp_path):
    """The reference is SUMO: with its default rule (factor null) the full-throttle drive
    ends at the decision step where, counting contact only (factor 0, the default), the
    env's near-miss flag first rises; the contact comes later, and the episode with contact
    is not counted as a near-miss."""
    first_flag: dict = {}
    for factor in (None, 0.0):
        env = dense_truth_env(tmp_path, factor)
        try:
            env.reset(seed=0)
            for step in range(1, 601):
                _, _, terminated, truncated, info = env.step(action(accel=1.0))
                if env._episode.metrics.near_miss_steps and factor not in first_flag:
                    first_flag[factor] = step
                if terminated or truncated:
                    break
            first_flag[(factor, "end")] = step
            episode = info["episode"]
            assert episode["collided"] and episode["near_misses"] == 0
        finally:
            env.close()
    registered = first_flag[(None, "end")]
    assert first_flag[0.0] == registered < first_flag[(0.0, "end")]


def test_truncation_at_the_route_end_and_metrics(truth_env):
    truth_env.reset(seed=0, options={"route": 1})
    steps = 0
    while True:
        _, _, terminated, truncated, info = truth_env.step(action())
        steps += 1
        if terminated or truncated:
            break
    assert truncated and not terminated
    assert steps == round(ROUTES["duration_s"] / truth_env.period_s)
    episode = info["episode"]
    assert episode["steps"] == steps and episode["collisions"] == 0
    assert episode["collision"] is None
    # SUMO's battery device and the distance driven give Ene-D
    assert episode["ene_d"] == pytest.approx(
        episode["energy_wh"] / 1000.0 / episode["distance_km"] * 100.0
    )
    assert 0.0 <= episode["ttc_r"] <= 100.0 and episode["vel"] > 0.0
    assert set(info["rewards"]) == {
        "safety",
        "efficiency",
        "comfort",
        "impact",
        "lane_centre",
        "lane_change",
        "collision",
    }


def test_emulated_perception_perturbs_what_the_policy_sees(tmp_path):
    settings = {
        "routes": {**ROUTES, "bands": ["medium"]},
        "perception": {
            "mode": "emulated",
            "assignment": "draw",
            "configurations": [{"model": "sparsebev", "skip": 4, "interpolation": "linear"}],
        },
    }
    env = DrivingEnv(settings, cache_dir=tmp_path)
    differences = []
    try:
        env.reset(seed=0, options={"route": 0})
        for _ in range(40):
            observation, *_ = env.step(action())
            ego = env.backend.ego()
            frame = snapshot(env.world.sensor, env.backend.time_s, ego, env.backend.neighbours())
            truth = env._observation(ego, ground_truth(frame), 0.0)["observation"]
            differences.append(np.abs(observation["observation"] - truth)[len(EGO_FEATURES) :])
        # frame 0 (reset), then the frames of 40 steps: the detector runs on every fifth
        frames = 1 + 40 * env.frames_per_step
        runs = -(-frames // 5)
        stream = env.perception.stream
        assert stream.runs == runs
        assert stream.flops == pytest.approx(runs * stream.flops_per_run)
    finally:
        env.close()
    assert np.mean(differences) > 1e-3  # detector errors, misses and ghosts show


def test_an_env_needs_levels_of_its_dictionarys_count(tmp_path, small_levels):
    by_level = [{"model": "sparsebev", "skip": 5, "interpolation": "linear"}] * 3
    settings = {"routes": ROUTES, "perception": {"by_level": by_level}}
    with pytest.raises(ValueError, match="2 difficulty levels but the configuration dictionary"):
        DrivingEnv(settings, cache_dir=tmp_path, levels=small_levels(2))


def test_each_route_runs_its_difficulty_levels_configuration(tmp_path, small_levels):
    by_level = [
        {"model": "sparsebev", "skip": 5, "interpolation": "linear"},
        {"model": "bevfusion", "skip": 0, "interpolation": "linear"},
    ]
    settings = {"routes": ROUTES, "perception": {"mode": "emulated", "by_level": by_level}}
    levels = small_levels(2)
    env = DrivingEnv(settings, split="test", cache_dir=tmp_path, levels=levels)
    try:
        # a route's true level is its kind's in the levels artefact
        drawn = draw_scenarios(env.world, env.settings.routes, env.settings.route_seed)
        assert env.route_level == {r.index: levels.level_of(r) for r in drawn}
        for index, route in enumerate(env.routes):
            _, info = env.reset(options={"route": index})
            assert info["level"] == env.route_level[route.index]
            assert info["configuration"]["model"] == by_level[info["level"] - 1]["model"]
            assert env.perception.stream.configuration.skip == by_level[info["level"] - 1]["skip"]
    finally:
        env.close()


def test_tracking_keeps_the_true_leader_in_view_through_missed_detections(tmp_path):
    """Against SUMO's truth: how often the real own-lane leader within 40 m is missing from
    the observation, with and without object permanence, on two dense routes (SparseBEV:
    about a fifth of those steps without tracking, measured)."""
    missing = {}
    for coast_s in (0.0, 1.0):
        settings = {
            "routes": {**ROUTES, "bands": ["high"]},
            "perception": {
                "mode": "emulated",
                "assignment": "draw",
                "configurations": [{"model": "sparsebev", "skip": 0, "interpolation": "linear"}],
                "tracking": {"coast_s": coast_s},
            },
        }
        env = DrivingEnv(settings, cache_dir=tmp_path)
        seen = lost = 0
        try:
            for route in range(2):
                env.reset(seed=route, options={"route": route})
                done = False
                while not done:
                    observation, _, terminated, truncated, _ = env.step(action())
                    done = terminated or truncated
                    ego = env.backend.ego()
                    frame = snapshot(
                        env.world.sensor, env.backend.time_s, ego, env.backend.neighbours()
                    )
                    truth = env._observation(ego, ground_truth(frame), 0.0)["observation"]
                    # gap over the 50 m sensor range: a true leader within 40 m
                    if slot(truth, "own_front", "gap") < 0.8:
                        seen += 1
                        lost += slot(observation["observation"], "own_front", "gap") >= 1.0
        finally:
            env.close()
        assert seen > 50
        missing[coast_s] = lost / seen
    assert missing[1.0] < 0.5 * missing[0.0], missing


def test_scored_perception_nds_ranks_configurations_and_is_off_by_default(tmp_path):
    """perception.score_nds: the episode's vehicle NDS of what perception reported on every
    frame (the devkit's algorithm, tested against nuscenes-devkit in test_nds). BEVFusion-e
    on every frame sees better than SparseBEV on every tenth frame carried forward, as the
    tuner's offline table ranks them, on the same route with the same actions."""
    scored = {}
    for name, configuration in (
        ("every_frame", {"model": "bevfusion_e", "skip": 0, "interpolation": "linear"}),
        ("every_tenth", {"model": "sparsebev", "skip": 9, "interpolation": "linear"}),
    ):
        perception = {"assignment": "draw", "configurations": [configuration], "score_nds": True}
        env = DrivingEnv(
            {"routes": {"count": 10, "duration_s": 20.0}, "perception": perception},
            split="test",
            cache_dir=tmp_path,
        )
        try:
            episode = drive_route(env)
        finally:
            env.close()
        scored[name] = episode["perception_nds"]
    assert 0.0 < scored["every_tenth"] < scored["every_frame"] - 0.1 <= 0.9, scored
    # aggregates pool the episodes' frames: one episode pooled is that episode's own NDS
    from enead.decision.metrics import (
        SCORED,
        pooled_nds_per_level,
        summarise,
        without_scored_boxes,
    )

    assert summarise([episode], env.device)["perception_nds"] == episode["perception_nds"]
    # per true level: each level's episodes pooled (a scored drive knows its route's true
    # level under `draw` too); episodes without a level are left out
    assert episode["level"] in (1, 2, 3, 4)
    assert pooled_nds_per_level([episode]) == {str(episode["level"]): episode["perception_nds"]}
    by_level = pooled_nds_per_level([{**episode, "level": 2}, {**episode, "level": 1}])
    assert by_level == {"1": episode["perception_nds"], "2": episode["perception_nds"]}
    assert pooled_nds_per_level([{**episode, "level": None}]) is None
    (written,) = without_scored_boxes([episode])
    assert SCORED in episode and SCORED not in written
    json.dumps(written)  # what metrics.json holds
    env = DrivingEnv({"routes": ROUTES}, cache_dir=tmp_path)
    try:
        assert drive_route(env)["perception_nds"] is None  # not scored unless asked
    finally:
        env.close()


def test_a_prediction_configuration_finds_the_trained_predictor_in_the_cache(tmp_path):
    """A dictionary may answer with `prediction` filling (the most accurate configuration of
    the hard levels is one): the env loads the predictor that +experiment=predictor saved
    into <cache_dir>/predictor/ (it used to be given none, and such a drive failed)."""
    from enead.perception.prediction import TrajectoryNet
    from enead.perception.predictor_experiment import save_weights

    configuration = {"model": "sparsebev", "skip": 2, "interpolation": "prediction"}
    perception = {"assignment": "draw", "configurations": [configuration]}
    settings = {"routes": ROUTES, "perception": perception}
    env = DrivingEnv(settings, cache_dir=tmp_path)
    with pytest.raises(RuntimeError, match="needs the trajectory predictor"):
        env.reset(seed=0, options={"route": 0})  # none trained yet: the message says how
    env.close()
    save_weights(TrajectoryNet(hidden=16), 16, tmp_path / "predictor" / "current.pt")
    env = DrivingEnv(settings, cache_dir=tmp_path)
    try:
        env.reset(seed=0, options={"route": 0})
        for _ in range(5):
            env.step(action())
        assert env.perception.predictor is not None and env.perception.stream.flops > 0
    finally:
        env.close()


def test_steady_ene_d_takes_the_change_of_kinetic_energy_out(truth_env):
    """Braking hard from cruise for a whole route: SUMO's battery device gets the kinetic
    energy back through recuperation, so the net energy is negative; with the change of
    kinetic energy taken out, what remains is what the drive lost (positive, and less than
    the kinetic energy: recuperation returned most of it)."""
    from enead.energy.driving import kwh_per_100km

    truth_env.reset(seed=0, options={"route": 1})
    start = truth_env.backend.ego().speed_mps
    while True:
        _, _, terminated, truncated, info = truth_env.step(action(accel=-1.0))
        if terminated or truncated:
            break
    end = truth_env.backend.ego().speed_mps
    episode = info["episode"]
    energy = truth_env.energy
    moving_mass_kg = energy.mass_kg + energy.rotating_mass_kg
    assert start > 10.0 and end < start
    kinetic_wh = episode["kinetic_wh"]
    assert kinetic_wh == pytest.approx(0.5 * moving_mass_kg * (end**2 - start**2) / 3600.0)
    assert episode["energy_wh"] < 0.0 < episode["energy_wh"] - kinetic_wh < -kinetic_wh
    assert episode["ene_d"] < 0.0 < episode["ene_d_steady"]
    assert episode["ene_d_steady"] == pytest.approx(
        kwh_per_100km(episode["energy_wh"] - kinetic_wh, episode["distance_km"])
    )
