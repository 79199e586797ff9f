# EneAD's embedded traffic world: real SUMO traffic on a motorway at 20 Hz.
# Schema: enead.world.config.WorldConfig. docs/world.md explains the model.
step_s: 0.05                    # 20 Hz, the paper's sensor rate
warmup_s: 20.0
lane_change_duration_s: 3.0     # SUMO's continuous lane changes (lateral motion is visible)
lateral_resolution_m: 0.4       # SUMO's sublane model, used when a policy drives the ego
# A collision is contact (the owner's decision): 0 counts only physical contact. null is
# SUMO's default, which registers one once a follower's gap falls below its minGap (2.5 m
# for the ego); those are reported beside as near-misses (docs/world.md)
collision_min_gap_factor: 0.0

road:
  lanes: [3, 4]
  lane_width_m: 3.75            # a motorway lane (EU and US standard)
  speed_limits_mps: [27.78, 30.56, 33.33]   # 100, 110, 120 km/h
  start_position_m: 1000.0

# Sizes: nuScenes train-set class means, as mmdetection3d's nuScenes anchor sizes (l, w, h):
# car 4.61 x 1.95 x 1.72, truck 6.74 x 2.46 x 2.73, bus 11.19 x 2.94 x 3.47. The 5% spread
# per dimension is an assumption. Dynamics: SUMO's vClass defaults (docs: Vehicle Type
# Parameter Defaults). Shares: an assumption for a European motorway (about 15% heavy vehicles).
classes:
  car:   {share: 0.85, length_m: 4.61, width_m: 1.95, height_m: 1.72, vclass: passenger,
          accel_mps2: 2.6, decel_mps2: 4.5, speed_factor: 1.0, max_speed_mps: 55.0}
  truck: {share: 0.10, length_m: 6.74, width_m: 2.46, height_m: 2.73, vclass: truck,
          accel_mps2: 1.3, decel_mps2: 4.0, speed_factor: 0.85, max_speed_mps: 36.1}
  bus:   {share: 0.05, length_m: 11.19, width_m: 2.94, height_m: 3.47, vclass: bus,
          accel_mps2: 1.2, decel_mps2: 4.0, speed_factor: 0.85, max_speed_mps: 36.1}

drivers:
  types_per_class: 8
  speed_deviation: 0.1          # SUMO's default speedDev for cars
  sigma: [0.2, 0.6]             # around SUMO's default 0.5
  tau_s: [0.9, 1.6]             # around SUMO's default 1.0
  min_gap_m: [2.0, 3.0]         # around SUMO's default 2.5

conditions:
  probabilities: {clear: 0.4, rain: 0.15, fog: 0.15, snow: 0.15, night: 0.15}
  severity_probabilities: [0.3333333333333333, 0.3333333333333333, 0.3333333333333334]
  # Drivers slow down in bad weather. Free-flow speed reductions reported by FHWA's
  # "Empirical Studies on Traffic Flow in Inclement Weather" (FHWA-HOP-07-073, 2006): light
  # rain 2-3.6%, heavy rain 6-9%, light snow 5-16%, heavy snow 5-19%, low visibility 10-12%.
  # Severity 1-3 is placed within those ranges; night (not in that study) is an assumption.
  speed_factor:
    clear: [1.0, 1.0, 1.0]
    rain: [0.98, 0.95, 0.92]
    fog: [0.95, 0.91, 0.88]
    snow: [0.95, 0.9, 0.84]
    night: [1.0, 0.99, 0.98]

window:
  half_length_m: 300.0
  spawn_clearance_m: 80.0       # beyond the 50 m sensor range and a bus length
  control_period_s: 0.5
  queue_zone_m: 60.0            # held at the congested speed above capacity (high density)

sensor:
  range_m: 50.0                 # nuScenes' detection range for car, truck and bus
  height_m: 1.84                # nuScenes' LiDAR height above the ground
  occlusion_rays: 24

# Densities are drawn within these parts of the paper's bands (veh/km/lane).
density_bands:
  low: [3.0, 9.5]
  medium: [10.0, 30.0]
  high: [30.5, 45.0]
