"""Driving energy Ene-D: SUMO's electric-vehicle model, vectorised over a trace.

The per-step balance of SUMO 1.28's ``Energy`` emission model (docs Models/Electric; the code is
utils/emissions/HelpersEnergy.cpp), for a step of length dt that ends at speed v with
acceleration a (so the step started at v0 = v - a dt, SUMO's Euler update):

    mech = m g sin(slope) v dt                       potential
         + 1/2 (m + m_rot) (v^2 - v0^2)              kinetic and rotating mass
         + 1/2 rho A c_w v^3 dt                      air drag (rho = 1.2041 kg/m^3)
         + c_roll m g v dt                           rolling resistance
         + c_rad m v^2 / r      (when the heading changed, r = v dt / |d heading|)
    E    = mech / eta_prop  if mech > 0  else  mech * eta_recup,   then  + P_const dt

in joules, reported in Wh. ``g`` is 9.80665 m/s^2: fitting SUMO's own output to the formula
shows SUMO uses standard gravity (9.81 misses emissionsDrivingCycle by 4e-4), and the
constant power is added after the drive efficiency. Both are checked against SUMO in
tests/test_energy_driving.py.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from enead.config.schemas import VehicleEnergyParams

GRAVITY_MPS2 = 9.80665
AIR_DENSITY_KG_PER_M3 = 1.2041
J_PER_WH = 3600.0
# SUMO clamps the turning radius to this interval to avoid division by zero and overflow.
MIN_RADIUS_M, MAX_RADIUS_M = 1e-4, 1e4


def kwh_per_100km(energy_wh: float, distance_km: float) -> float:
    """Energy per distance in kWh/100 km; NaN when nothing was driven."""
    if distance_km <= 0.0:
        return math.nan
    return energy_wh / 1000.0 / distance_km * 100.0


@dataclass(frozen=True)
class DrivingEnergy:
    """Ene-D of one trace."""

    step_wh: NDArray[np.float64]  # battery energy per step, positive = drawn, negative = recovered
    consumed_wh: float  # SUMO's device.battery totalEnergyConsumed (positive steps)
    regenerated_wh: float  # SUMO's totalEnergyRegenerated (negative steps, as a positive number)
    distance_km: float
    duration_s: float

    @property
    def net_wh(self) -> float:
        return self.consumed_wh - self.regenerated_wh

    @property
    def kwh_per_100km(self) -> float:
        return kwh_per_100km(self.net_wh, self.distance_km)

    def summary(self) -> dict[str, float]:
        return {
            "net_wh": self.net_wh,
            "consumed_wh": self.consumed_wh,
            "regenerated_wh": self.regenerated_wh,
            "distance_km": self.distance_km,
            "duration_s": self.duration_s,
            "kwh_per_100km": self.kwh_per_100km,
        }


def _as_array(name: str, values: ArrayLike, n: int) -> NDArray[np.float64]:
    array = np.broadcast_to(np.asarray(values, dtype=np.float64), (n,))
    if not np.all(np.isfinite(array)):
        index = int(np.flatnonzero(~np.isfinite(array))[0])
        raise ValueError(f"{name}[{index}] is {array[index]}: every value must be finite")
    return array


def step_energy_j(
    speed_mps: ArrayLike,
    accel_mps2: ArrayLike,
    dt_s: ArrayLike,
    params: VehicleEnergyParams,
    slope_deg: ArrayLike = 0.0,
    heading_change_rad: ArrayLike = 0.0,
) -> NDArray[np.float64]:
    """Battery energy of each step in joules (SUMO's balance, see the module docstring)."""
    v = np.asarray(speed_mps, dtype=np.float64)
    n = v.shape[0]
    a = _as_array("accel_mps2", accel_mps2, n)
    dt = _as_array("dt_s", dt_s, n)
    slope = np.deg2rad(_as_array("slope_deg", slope_deg, n))
    turn = _as_array("heading_change_rad", heading_change_rad, n)
    m = params.mass_kg
    v0 = v - a * dt
    mech = (
        m * GRAVITY_MPS2 * np.sin(slope) * v * dt
        + 0.5 * (m + params.rotating_mass_kg) * (v * v - v0 * v0)
        + 0.5
        * AIR_DENSITY_KG_PER_M3
        * params.front_surface_area_m2
        * params.air_drag_coefficient
        * v**3
        * dt
        + params.roll_drag_coefficient * m * GRAVITY_MPS2 * v * dt
    )
    turning = turn != 0.0
    if np.any(turning):
        with np.errstate(divide="ignore"):
            radius = np.clip(v * dt / np.abs(turn), MIN_RADIUS_M, MAX_RADIUS_M)
        mech = mech + np.where(turning, params.radial_drag_coefficient * m * v * v / radius, 0.0)
    battery = np.where(
        mech > 0.0, mech / params.propulsion_efficiency, mech * params.recuperation_efficiency
    )
    return battery + params.constant_power_intake_w * dt


def turning_energy_j(
    speed_mps: float,
    accel_mps2: float,
    dt_s: float,
    params: VehicleEnergyParams,
    heading_change_rad: float,
    charged_change_rad: float,
) -> float:
    """One flat step's battery energy with ``heading_change_rad`` less that with
    ``charged_change_rad`` (joules): what SUMO's balance adds for a turn it did not see.
    Scalar arithmetic, per frame of the closed loop (numpy's per-call overhead is 100x the
    arithmetic); equal to the difference of two ``step_energy_j`` calls (tested to 1e-9)."""
    v, m = speed_mps, params.mass_kg
    v0 = v - accel_mps2 * dt_s
    mech = (
        0.5 * (m + params.rotating_mass_kg) * (v * v - v0 * v0)
        + 0.5 * AIR_DENSITY_KG_PER_M3 * params.front_surface_area_m2
        * params.air_drag_coefficient * v**3 * dt_s
        + params.roll_drag_coefficient * m * GRAVITY_MPS2 * v * dt_s
    )  # fmt: skip

    def battery(turn: float) -> float:
        total = mech
        if turn != 0.0:
            radius = min(max(v * dt_s / abs(turn), MIN_RADIUS_M), MAX_RADIUS_M)
            total += params.radial_drag_coefficient * m * v * v / radius
        if total > 0.0:
            return total / params.propulsion_efficiency
        return total * params.recuperation_efficiency

    return battery(heading_change_rad) - battery(charged_change_rad)


def driving_energy(
    speed_mps: ArrayLike,
    accel_mps2: ArrayLike,
    dt_s: ArrayLike,
    params: VehicleEnergyParams | None = None,
    slope_deg: ArrayLike = 0.0,
    heading_change_rad: ArrayLike = 0.0,
) -> DrivingEnergy:
    """Ene-D of a trace of steps, each ending at ``speed_mps`` with ``accel_mps2``."""
    params = params or VehicleEnergyParams()
    v = np.asarray(speed_mps, dtype=np.float64)
    if v.ndim != 1:
        raise ValueError(f"speed_mps must be one-dimensional, got shape {v.shape}")
    _as_array("speed_mps", v, v.shape[0])
    if np.any(v < 0.0):
        index = int(np.flatnonzero(v < 0.0)[0])
        raise ValueError(f"speed_mps[{index}] = {v[index]} is negative")
    dt = _as_array("dt_s", dt_s, v.shape[0])
    if np.any(dt <= 0.0):
        index = int(np.flatnonzero(dt <= 0.0)[0])
        raise ValueError(f"dt_s[{index}] = {dt[index]}: every step must have a positive length")
    step_wh = step_energy_j(v, accel_mps2, dt, params, slope_deg, heading_change_rad) / J_PER_WH
    return DrivingEnergy(
        step_wh=step_wh,
        consumed_wh=float(step_wh[step_wh > 0.0].sum()),
        regenerated_wh=float(-step_wh[step_wh < 0.0].sum()),
        distance_km=float(np.sum(v * dt)) / 1000.0,
        duration_s=float(dt.sum()),
    )


def heading_change_rad(heading_deg: ArrayLike) -> NDArray[np.float64]:
    """Per-step heading change (wrapped to [-pi, pi)) from headings in degrees; 0 for step 0."""
    heading = np.asarray(heading_deg, dtype=np.float64)
    change = np.zeros_like(heading)
    change[1:] = (heading[1:] - heading[:-1] + 180.0) % 360.0 - 180.0
    return np.deg2rad(change)
