# @package hydra.callbacks
# The paper's RL table (safety, efficiency, comfort, impact per agent on the test routes with
# perturbed perception), mean ± std over the training seeds of the multirun:
# <sweep dir>/decision_agents.md and .csv.
decision_table:
  _target_: enead.report.table.GroupedMetricsTable
  name: decision_agents
  group: agent
  title: "Robust decision: the agents on the test routes (perturbed perception)"
  note: >-
    Measured on the embedded world (SUMO routes; perception emulated at 20 Hz under the
    configured perception configurations); mean ± std over training seeds. TTC-R in % of
    decision steps with TTC < 4 s, VEL in m/s, AC = mean |jerk| in m/s^3, DEC = mean rear
    deceleration after the ego's lane changes and hard braking in m/s^2. "paper" columns: the
    paper's RL evaluation table (CARLA; it labels AC in m/s^2 and DEC in m/s; RBP-DQN there is
    our rpdqn).
  columns:
    - {header: "TTC-R (%)", key: test.overall.ttc_r, format: ".2f"}
    - {header: "VEL (m/s)", key: test.overall.vel, format: ".2f"}
    - {header: "AC (m/s^3)", key: test.overall.ac, format: ".2f"}
    - {header: "DEC (m/s^2)", key: test.overall.dec, format: ".2f"}
    - {header: "collisions / test routes", key: test.overall.collisions, format: ".1f"}
    # the same networks on the same routes with ground-truth perception: what perception costs
    - {header: "TTC-R on ground truth (%)", key: test_ground_truth.overall.ttc_r, format: ".2f"}
    - {header: "collisions on ground truth", key: test_ground_truth.overall.collisions, format: ".1f"}
    - {header: "Ene-D (kWh/100 km)", key: test.overall.ene_d, format: ".2f"}
    - {header: "training frames", key: training.frames, format: ".0f"}
    - {header: "training (s)", key: training.seconds, format: ".0f"}
  reference_columns:
    - {header: "paper TTC-R (%)", key: ttc_r, format: ".2f"}
    - {header: "paper VEL", key: vel, format: ".2f"}
    - {header: "paper AC", key: ac, format: ".2f"}
    - {header: "paper DEC", key: dec, format: ".2f"}
  reference:
    enead: {ttc_r: 2.13, vel: 18.38, ac: 0.92, dec: 0.44}
    rpdqn: {ttc_r: 3.45, vel: 18.31, ac: 1.14, dec: 0.52}
    pdqn: {ttc_r: 4.37, vel: 18.17, ac: 1.29, dec: 0.58}
    pddpg: {ttc_r: 6.42, vel: 18.08, ac: 1.45, dec: 0.64}
