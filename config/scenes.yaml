# What each use of the release model needs, and the level it uses (deploy_ros.dynamics.scenes).
# Tolerances are on the key points (m) and on every released square's latch time (s), against the
# reference level in the scene's environment; timing_tolerance_s: null means the scene looks at
# the sequence of configurations (compared at equal mean progress), not at when they happen.
# rate_hz is how often the scene samples configurations. environment: flight (0 g, no air, no
# retractor) or ground (1 g with a gravity offload, air drag, the cord retractor).
# consumers take their level from the scene: predictor (the predictor's stream), envelope (its
# latch-time envelope for the monitor), structure_simulator (the mock plant's dynamics timing),
# figures (`deploy-ros figures`). `level` is the cheapest level meeting the tolerances:
# `deploy-ros bench` measures it, and test_scene_table_levels_are_the_ones_the_selection_gives
# fails if a level here differs from what the selection gives.
scenes:
  figures:
    description: "The paper's Fig. 12 snapshots (deploy-ros figures): a 2.4 m wide structure drawn about 300 px wide, 8 mm of structure per pixel."
    environment: flight
    consumers: [figures]
    level: reference
    position_tolerance_m: 8.0e-3
    timing_tolerance_s: null
    rate_hz: 50.0
  live_monitor:
    description: "The predictor's stream in orbit: the expected configuration during a release, against sensors resolving about 2 mm and 0.2 deg."
    environment: flight
    consumers: [predictor]
    level: reference
    position_tolerance_m: 1.0e-3
    timing_tolerance_s: 5.0e-3
    rate_hz: 200.0
  monitor_envelope:
    description: "The monitor's latch-time envelope in orbit: when each release should have started and latched; within a tenth of a 0.5 s latch."
    environment: flight
    consumers: [envelope]
    level: reference
    position_tolerance_m: 1.0
    timing_tolerance_s: 5.0e-2
    rate_hz: 50.0
  plant:
    description: "The structure simulator's own timing in orbit: the truth the monitor is tested against, to a fifth of its 50 Hz sample."
    environment: flight
    consumers: [structure_simulator]
    level: reference
    position_tolerance_m: 1.0
    timing_tolerance_s: 4.0e-3
    rate_hz: 50.0
  ground_live_monitor:
    description: "The predictor's stream in a ground test, as live_monitor."
    environment: ground
    consumers: [predictor]
    level: reference
    position_tolerance_m: 1.0e-3
    timing_tolerance_s: 5.0e-3
    rate_hz: 200.0
  ground_monitor_envelope:
    description: "The monitor's latch-time envelope in a ground test, as monitor_envelope."
    environment: ground
    consumers: [envelope]
    level: reference
    position_tolerance_m: 1.0
    timing_tolerance_s: 5.0e-2
    rate_hz: 50.0
  ground_plant:
    description: "The structure simulator's own timing in a ground test, as plant."
    environment: ground
    consumers: [structure_simulator]
    level: reference
    position_tolerance_m: 1.0
    timing_tolerance_s: 4.0e-3
    rate_hz: 50.0
