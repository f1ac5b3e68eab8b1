# What each use of the deployment model needs (deploy_ros.benchmark.fidelity): the cheapest
# fidelity level meeting a scene's tolerances is selected and its cost compared with the full
# model in `deploy-ros bench`. Tolerances are on the key points (m) and on the latch time (s);
# timing_tolerance_s: null means the scene looks at the sequence of configurations, not at when
# they happen. rate_hz is how often the scene samples configurations.
scenes:
  sequencing_check:
    description: "The planner's check of a release scheme before a run: envelope height, cord and connector distances along the path (paper Figs. 9-11)."
    position_tolerance_m: 1.0e-6
    timing_tolerance_s: null
    rate_hz: 50.0
  figures:
    description: "Snapshots of the deployment sequence (paper Fig. 12): a millimetre is below a line's width on the page."
    position_tolerance_m: 1.0e-3
    timing_tolerance_s: null
    rate_hz: 50.0
  monitor_envelope:
    description: "The monitor's latch-time envelope: when each release should have started and latched; within a tenth of the 0.5 s latch."
    position_tolerance_m: 1.0
    timing_tolerance_s: 5.0e-2
    rate_hz: 50.0
  live_monitor:
    description: "The predictor's stream: expected configuration for the divergence monitor during a release, against sensors resolving about 2 mm and 0.2 deg."
    position_tolerance_m: 1.0e-3
    timing_tolerance_s: 5.0e-3
    rate_hz: 200.0
  test_replay:
    description: "Compare a recorded release with the model sample by sample at 1 kHz."
    position_tolerance_m: 1.0e-6
    timing_tolerance_s: 1.0e-6
    rate_hz: 1000.0
