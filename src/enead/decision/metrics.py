"""Driving metrics per episode, aggregated overall and per density band (the paper's RL table).

- TTC-R: share of decision steps with a time to collision below G = 4 s (percent);
- VEL: mean speed (m/s);
- AC: mean absolute acceleration change per second, |jerk| (m/s^3);
- DEC: mean deceleration of the rear vehicle during the impact windows that follow the
  ego's lane changes and hard braking (m/s^2; 0 when there was none);
- collisions: episodes that ended in a collision (contact, by default);
- near-misses: episodes without contact in which a bumper gap in the ego's lane fell below
  the follower's minGap (what SUMO's default rule registers as a collision);
- Ene-D: net driving energy over distance (kWh/100 km; SUMO's battery device on ``sumo``,
  the foundation's model on ``highway``); Ene-P: perception energy over distance
  (kWh/100 km, emulated FLOPs / eta), the difficulty classifier's share included when one
  runs in the loop; Ene-Q: that share alone; DR: driving range, km per kWh of Ene-D + Ene-P;
  distance (km);
- switches per km: perception-configuration switches that predicted levels caused;
- perception NDS (with ``perception.score_nds``): the vehicle NDS of what perception reported
  on every frame against the truth (the devkit's algorithm), per episode, and in aggregates
  over the episodes' frames pooled.

Aggregates pool the steps of all episodes (a long episode weighs more), and energy is total
energy over total distance.
"""

from __future__ import annotations

import math
from dataclasses import asdict
from typing import Any

from enead.energy.driving import kwh_per_100km
from enead.energy.perception import driving_range_km_per_kwh, ene_p_kwh_per_100km
from enead.perception.nds import Boxes, concat_frames
from enead.world.config import DENSITY_BANDS

# an episode record's key for its scored boxes (perception.score_nds): in memory only
SCORED = "scored_boxes"


class EpisodeMetrics:
    """Accumulates one episode's steps."""

    def __init__(self, route, configuration, level: int | None = None) -> None:
        self.route, self.configuration, self.level = route, configuration, level
        self.steps = self.unsafe_steps = 0
        self.speed_sum = self.abs_jerk_sum = self.distance_m = 0.0
        self.dec_sum, self.dec_steps = 0.0, 0
        self.collided = False
        self.collision: dict[str, Any] | None = None  # the backend's record of it
        self.near_miss_steps = 0  # steps with a gap below the follower's minGap
        self.lane_changes = 0
        self.last_lane: int | None = None
        self.switches = 0  # configuration changes after the first choice
        self.level_timeline: list[list] = []  # [time_s, predicted level, configuration]
        self.predictions: dict[int, int] = {}  # predicted level -> classifications

    def predicted(self, level: int) -> None:
        """One classification in the loop (compared with the route's true level)."""
        self.predictions[int(level)] = self.predictions.get(int(level), 0) + 1

    def level_switch(self, time_s: float, level: int, configuration) -> None:
        """A predicted level picked ``configuration`` (the first call: the starting one)."""
        if self.level_timeline:
            self.switches += 1
        self.level_timeline.append([round(float(time_s), 3), int(level), asdict(configuration)])

    def add(
        self,
        *,
        ttc_s: float,
        ttc_threshold_s: float,
        speed_mps: float,
        jerk_mps3: float,
        rear_decel_mps2: float,
        distance_m: float,
        collided: bool,
        lane_change: bool,
        lane: int,
        near_miss: bool = False,
    ) -> None:
        self.steps += 1
        self.near_miss_steps += int(near_miss)
        self.unsafe_steps += int(0.0 <= ttc_s < ttc_threshold_s)
        self.speed_sum += speed_mps
        self.abs_jerk_sum += abs(jerk_mps3)
        self.distance_m += distance_m
        if not math.isnan(rear_decel_mps2):
            self.dec_sum += max(0.0, rear_decel_mps2)
            self.dec_steps += 1
        self.collided = self.collided or collided
        if self.last_lane is not None and lane_change:
            self.lane_changes += 1
        self.last_lane = lane

    def finish(
        self,
        energy_wh: float | None,
        perception_flops: float,
        device,
        classifier_flops: float = 0.0,
        classifications: list | None = None,
        scored: tuple[Boxes, Boxes, int] | None = None,
        kinetic_wh: float | None = None,
        step_s: float | None = None,
        frames_per_step: int | None = None,
    ) -> dict[str, Any]:
        """The episode's record; ``perception_flops`` includes ``classifier_flops``;
        ``scored``: (truth, perceived, frames) of every frame (perception.score_nds), kept
        under SCORED for the pooled aggregate and scored here on its own; ``step_s`` and
        ``frames_per_step``: the env's decision period and perception frames per step, so
        that a record's steps convert to time and frames without restating the env;
        ``classifications``: the level source's [level before its rule, uncertainty] per
        classification, where it reports them (EneAD's classifier: the MC-dropout argmax
        and u, from which any threshold's decisions follow)."""
        raw = self._raw(self.distance_m / 1000.0, energy_wh, perception_flops)
        raw["classifier_flops"] = classifier_flops
        raw["kinetic_wh"] = kinetic_wh  # the change of the ego's kinetic energy, end - start
        raw["switches"] = self.switches
        route = self.route
        return {
            "route": route.index,
            "band": route.density_band,
            "condition": route.condition,
            "severity": route.severity,
            "density_veh_per_km_lane": route.density_veh_per_km_lane,
            "lanes": route.lanes,
            "configuration": asdict(self.configuration) if self.configuration else None,
            "level": self.level,
            "lane_changes": self.lane_changes,
            "step_s": step_s,
            "frames_per_step": frames_per_step,
            "collision": self.collision,
            "level_timeline": self.level_timeline,
            "predictions": {str(k): v for k, v in sorted(self.predictions.items())},
            "classifications": [list(c) for c in classifications] if classifications else None,
            "device": device.name,
            **raw,
            **summarise([raw], device),
            "perception_nds": _nds(*scored) if scored is not None else None,
            **({SCORED: scored} if scored is not None else {}),
        }

    def _raw(self, distance_km, energy_wh, perception_flops) -> dict[str, Any]:
        return {
            "steps": self.steps,
            "unsafe_steps": self.unsafe_steps,
            "speed_sum": self.speed_sum,
            "abs_jerk_sum": self.abs_jerk_sum,
            "dec_sum": self.dec_sum,
            "dec_steps": self.dec_steps,
            "collided": self.collided,
            "near_miss_steps": self.near_miss_steps,
            "distance_km": distance_km,
            "energy_wh": energy_wh,
            "perception_flops": perception_flops,
        }


def summarise(episodes: list[dict[str, Any]], device) -> dict[str, float]:
    """The metrics of a set of episodes (pooled steps; energy over total distance)."""
    steps = sum(e["steps"] for e in episodes)
    distance = sum(e["distance_km"] for e in episodes)
    energies = [e["energy_wh"] for e in episodes]
    energy = None if any(v is None for v in energies) else sum(energies)
    flops = sum(e["perception_flops"] for e in episodes)
    classifier_flops = sum(e.get("classifier_flops", 0.0) for e in episodes)
    dec_steps = sum(e["dec_steps"] for e in episodes)
    ene_d = kwh_per_100km(energy, distance) if energy is not None and distance else math.nan
    # Ene-D with the change of kinetic energy taken out: what the drive would have drawn had
    # it ended as fast as it started (the drivetrain's efficiency on that share ignored)
    kinetic = [e.get("kinetic_wh") for e in episodes]
    ene_d_steady = (
        kwh_per_100km(energy - sum(kinetic), distance)
        if energy is not None and distance and None not in kinetic
        else math.nan
    )
    ene_p = ene_p_kwh_per_100km(flops, distance, device) if distance else math.nan
    return {
        "episodes": len(episodes),
        "ttc_r": 100.0 * sum(e["unsafe_steps"] for e in episodes) / steps if steps else math.nan,
        "vel": sum(e["speed_sum"] for e in episodes) / steps if steps else math.nan,
        "ac": sum(e["abs_jerk_sum"] for e in episodes) / steps if steps else math.nan,
        "dec": sum(e["dec_sum"] for e in episodes) / dec_steps if dec_steps else 0.0,
        "collisions": sum(int(e["collided"]) for e in episodes),
        # a gap below the follower's minGap without contact: SUMO's default rule's collision
        "near_misses": sum(
            int(e.get("near_miss_steps", 0) > 0 and not e["collided"]) for e in episodes
        ),
        "ene_d": ene_d,
        "ene_d_steady": ene_d_steady,
        "ene_p": ene_p,
        "ene_q": ene_p_kwh_per_100km(classifier_flops, distance, device) if distance else math.nan,
        "dr": driving_range_km_per_kwh(ene_p, ene_d),
        "switches_per_km": (
            sum(e.get("switches", 0) for e in episodes) / distance if distance else math.nan
        ),
        "distance_km": distance,
        "perception_nds": pooled_nds(episodes),
    }


def pooled_nds(episodes: list[dict[str, Any]]) -> float:
    """Vehicle NDS of the scored episodes' frames pooled (as the tuner pools a level's
    scenarios into one NDS; a mean of per-episode NDS reads lower: each episode's rare
    classes get an AP of their own); NaN without scored episodes."""
    parts = [e[SCORED] for e in episodes if e.get(SCORED) is not None]
    if not parts:
        return math.nan
    frames = [p[2] for p in parts]
    truth, total = concat_frames([p[0] for p in parts], frames)
    perceived, _ = concat_frames([p[1] for p in parts], frames)
    return _nds(truth, perceived, total)


def pooled_nds_per_level(episodes: list[dict[str, Any]]) -> dict[str, float] | None:
    """{true level: pooled NDS of that level's scored episodes}: what perception delivered in
    the loop, comparable with the accuracy the tuner measured for the level's configuration;
    None without scored episodes that know their level."""
    levels = sorted(
        {e["level"] for e in episodes if e.get(SCORED) is not None and e.get("level") is not None}
    )
    if not levels:
        return None
    return {
        str(level): pooled_nds([e for e in episodes if e["level"] == level]) for level in levels
    }


def _nds(truth: Boxes, perceived: Boxes, frames: int) -> float | None:
    from enead.perception.nds import vehicle_metrics

    return float(vehicle_metrics(truth, perceived, frames).nds) if len(truth) else None


def without_scored_boxes(episodes: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The episode records as written to metrics.json (the scored boxes left out)."""
    return [{k: v for k, v in e.items() if k != SCORED} for e in episodes]


def aggregate(episodes: list[dict[str, Any]], device) -> dict[str, Any]:
    """{"overall": metrics, "bands": {band: metrics}} over finished episodes."""
    bands = {
        band: summarise([e for e in episodes if e["band"] == band], device)
        for band in DENSITY_BANDS
        if any(e["band"] == band for e in episodes)
    }
    return {"overall": summarise(episodes, device), "bands": bands}
