"""The ``sumo`` backend: the traffic world's own simulation (libsumo), ego driven by the policy."""

from __future__ import annotations

from pathlib import Path

from enead.config.schemas import VehicleEnergyParams
from enead.world.config import WorldConfig
from enead.world.kinematic_ego import LATERAL_MODELS, KinematicEgoSimulation
from enead.world.scenario import ScenarioSpec
from enead.world.sim import EGO_SIZE_M, EgoState, HighwaySimulation, Neighbours


class SumoBackend:
    """One route at a time in SUMO at 20 Hz; Ene-D from SUMO's battery device.

    ``lateral_model``: ``sublane`` moves the ego sideways with SUMO's sublane model (SL2015,
    the traffic too); ``kinematic`` runs SUMO without it and moves the ego by the same rule
    itself (enead.world.kinematic_ego: 4-8x cheaper SUMO steps at medium and high density).
    """

    name = "sumo"
    ego_size_lwh = EGO_SIZE_M

    def __init__(
        self,
        world: WorldConfig,
        energy: VehicleEnergyParams,
        cache_dir: Path,
        lateral_model: str = "sublane",
    ) -> None:
        if lateral_model not in LATERAL_MODELS:
            raise ValueError(f"lateral_model = {lateral_model!r}; allowed: {list(LATERAL_MODELS)}")
        self.world, self.energy, self.cache_dir = world, energy, Path(cache_dir)
        self.lateral_model = lateral_model
        self.sim: HighwaySimulation | None = None
        self._battery_start = (0.0, 0.0)

    @property
    def step_s(self) -> float:
        return self.world.step_s

    def start(self, scenario: ScenarioSpec) -> None:
        self.close()
        if self.lateral_model == "kinematic":
            self.sim = KinematicEgoSimulation(self.world, scenario, self.energy, self.cache_dir)
        else:
            self.sim = HighwaySimulation(
                self.world, scenario, self.energy, self.cache_dir, ego_control="policy"
            )
        self.sim.start()
        self._battery_start = self.sim.battery_energy_wh()

    def control(self, accel_mps2: float, lateral_target_m: float) -> None:
        self.sim.apply_ego_control(accel_mps2, lateral_target_m=lateral_target_m)

    def step(self) -> None:
        self.sim.step()

    @property
    def time_s(self) -> float:
        return self.sim.time_s

    def ego(self) -> EgoState:
        return self.sim.ego_state()

    def neighbours(self) -> Neighbours:
        return self.sim.neighbours()

    def min_gap_m(self, track: int) -> float:
        return self.sim.min_gap_m(track)

    def collided(self) -> bool:
        return self.sim.ego_collided()

    def collision(self) -> dict | None:
        return self.sim.ego_collision()

    def energy_wh(self) -> float:
        """Net energy since the route started (SUMO's battery: consumed - regenerated)."""
        consumed, regenerated = self.sim.battery_energy_wh()
        return (consumed - self._battery_start[0]) - (regenerated - self._battery_start[1])

    def close(self) -> None:
        if self.sim is not None:
            self.sim.close()
            self.sim = None
