# deploy_ros parameter file: one section per node (ROS 2 parameter file format), read by
# `deploy-ros launch [CONFIG]` and by `ros2 launch deploy_ros deploy.launch.py`.
# The default: the 1.7 m 3-square prototype (structure in prototype_1p7m.yaml) with mock hardware.
# Relative paths (launcher.structure_file and every *_file / *_dir parameter) are relative to this
# file's directory. Every node declares its parameters with the defaults shown here; see the
# class docstring of each node in deploy_ros/nodes/ for the full list.

launcher:
  ros__parameters:
    structure_file: prototype_1p7m.yaml   # structure.* for every node; passed before this file
    # Processes, in start order: a node name, or name=executable for a second node of one kind.
    # Every node is a managed (lifecycle) node: lifecycle_manager configures and activates them.
    nodes: [recorder, sequencer, coil_mechanism, "hairpin_set1=hairpin_actuator", "hairpin_set2=hairpin_actuator",
            predictor, structure_simulator, monitor, lifecycle_manager]
    startup_timeout_s: 30.0   # every node up, every actuator reporting, a monitor verdict, the recorder subscribed
    run_timeout_s: 300.0      # the whole deployment
    hold_timeout_s: 20.0      # a HOLD longer than this is aborted (0 = wait for an operator)
    rest_timeout_s: 5.0       # a run that did not deploy: wait this long for the coil to come to rest
                              # (its STOP carried out) before the nodes are stopped (0 = do not wait)
    step_mode: false
    authenticate: true        # a fresh keystore per run: an Ed25519 key per sender (docs/security.md)
    # Which machine runs what (README "Across machines"): host name: its nodes, and `launcher` on the
    # host that runs the deployment (sends the goal, holds the operator key). Unset: everything on
    # one host, "local". Across three machines:
    # hosts:
    #   flight: [sequencer, predictor, monitor, lifecycle_manager]
    #   actuators: [coil_mechanism, hairpin_set1, hairpin_set2, structure_simulator]
    #   ground: [launcher, recorder]

lifecycle_manager:
  ros__parameters:
    # Brings the nodes up in order (configure, then activate) and is ACTIVE only while every one
    # is: `ros2 lifecycle get /lifecycle_manager` is the system's readiness.
    # node_names: unset = every other node of launcher.nodes, in that order.
    autostart: true
    transition_timeout_s: 30.0  # a node's lifecycle service found and answered within
    check_period_s: 1.0         # each node's state asked this often while ACTIVE
    check_timeout_s: 2.0        # a node whose get_state is not answered within this is lost
    retry_period_s: 2.0         # not ACTIVE: bring-up tried again this often (a restarted node)

recorder:
  ros__parameters:
    # Every topic to an MCAP file, with the launch configuration, structure and sequence files embedded.
    run_name: prototype_1p7m
    output_path: ""           # "" with deploy-ros launch: <run dir>/<run_name>-<UTC start>.mcap
                              # (ros2 launch: runs/<run_name>-<UTC start>.mcap in the working directory)
    config_file: ""           # "" with deploy-ros launch: this file
    structure_file: ""        # "" with deploy-ros launch: launcher.structure_file
    sequence_file: ""         # "" with deploy-ros launch: the sequencer's sequence_file
    record_rosout: true
    niceness: 10              # lower CPU priority than the control nodes

sequencer:
  ros__parameters:
    sequence_file: sequence_default.yaml
    known_actuators: [set1_arm0, set1_arm1, set1_arm2, set1_arm3, set2_arm0, set2_arm1, set2_arm2, set2_arm3]
    journal_dir: ""           # "" with deploy-ros launch: <run dir>/journal
    key_dir: ""               # deploy-ros launch sets it (every node) when launcher.authenticate is true
    reaction_warn: hold
    reaction_fatal: abort
    reaction_stale: hold
    reaction_settle_timeout: abort
    monitor_timeout_s: 1.0
    actuator_timeout_s: 2.0
    reaction_actuator_lost: hold
    liveness_resume_after_s: 1.0   # a hold for lost liveness resumes once everything is heard this long
    liveness_hold_timeout_s: 15.0  # a step held for lost liveness longer than this aborts (docs/sequencer.md)
    start_timeout_s: 5.0
    tick_rate_hz: 20.0
    state_rate_hz: 2.0

coil_mechanism:
  ros__parameters:
    drum_radius_m: 0.1
    arm_length_m: 1.2
    max_rate_rad_s: 2.0
    max_accel_rad_s2: 1.0
    max_cord_tension_n: 4.0
    tension_rate_n_s: 2.0
    rate_hz: 20.0
    fault_jam_at_extension: -1.0
    key_dir: ""
    state_dir: ""             # "" with deploy-ros launch: <run dir>/state (survives a restart)

hairpin_set1:
  ros__parameters:
    actuator_ids: [set1_arm0, set1_arm1, set1_arm2, set1_arm3]
    set_ids: [set1, set1, set1, set1]
    arm_window_s: 2.0
    release_latency_s: 0.1
    status_rate_hz: 2.0
    fault_stuck: ""
    fault_late: ""
    fault_late_s: 1.0
    fault_nack: ""
    fault_nack_result: FAILED
    key_dir: ""
    state_dir: ""             # "" with deploy-ros launch: <run dir>/state (survives a restart)

hairpin_set2:
  ros__parameters:
    actuator_ids: [set2_arm0, set2_arm1, set2_arm2, set2_arm3]
    set_ids: [set2, set2, set2, set2]
    arm_window_s: 2.0
    release_latency_s: 0.1
    status_rate_hz: 2.0
    fault_stuck: ""
    fault_late: ""
    fault_late_s: 1.0
    fault_nack: ""
    fault_nack_result: FAILED
    key_dir: ""
    state_dir: ""             # "" with deploy-ros launch: <run dir>/state (survives a restart)

predictor:
  ros__parameters:
    sequence_file: sequence_default.yaml
    rate_hz: 50.0
    environment: flight       # flight | ground: the config/scenes.yaml rows the levels come from
    level: ""                 # the stream's level; "": the scene table's (reference in flight)
    envelope_level: ""        # the envelope's level; "": the scene table's (reference in flight)
    release_duration_s: 2.0   # the nominal-path level's snap
    envelope:                 # when each arm must have started and latched (docs/monitor.md)
      slowest: 2.0            # latest start / latch: this factor of the predicted times ...
      fastest: 0.5            # ... and a latch before this factor is early (reported, no fault)
      arm_spread: 0.05        # an arm's own duration may differ from its set's by this fraction
      allowance_s: 0.1        # added to the latest start and latch
      learned_ratio: 2.0      # after a release was seen: its time scale / and x this
    learn: true               # rescale later releases by the time scale the releases seen showed
    use_sim_time: false

structure_simulator:
  ros__parameters:
    sequence_file: sequence_default.yaml
    rate_hz: 50.0
    # the simulated structure's own truth, independent of the predictor's parameters:
    plant_structure_file: ""  # its geometry as built ("" = launcher.structure_file's); e.g.
                              # plant_1p7m_jams_release1.yaml: release 1 jams, set 2 must not fire
    release_duration_s: 2.0   # each release's duration along smoothstep (timing nominal)
    timing: dynamics          # nominal | dynamics (properties drawn within PROPERTY_RANGES): a structure
                              # deploying in its own time, as the predictor's default levels expect
    environment: flight       # flight | ground: where it deploys (timing dynamics)
    level: ""                 # its dynamics' level; "": config/scenes.yaml's (reference in flight)
    arm_spread: 0.02          # each arm's release duration within +-2 % of its set's
    bias_fraction: 1.0        # constant sensor bias within +-this fraction of SENSOR_BIAS_SPEC
    noise_fold_deg: 0.2
    noise_size: 0.002
    seed: 1                   # draws the structure (durations, bias, properties) and its noise
    fault_inner_square_incomplete: false
    fault_lagging_arm: -1
    fault_lag_s: 0.0
    fault_stuck_hairpin: ""
    fault_dropout: false
    use_sim_time: false

monitor:
  ros__parameters:
    rate_hz: 10.0
    diagnostics_rate_hz: 1.0
    # Detectors, thresholds, noise, settling: every field of MonitorConfig
    # (deploy_ros/monitoring/monitor.py) as a parameter, e.g. thresholds.inner_fold.warn: 10.0,
    # chi2.window: 5, detectors: [threshold, chi2, cusum]. Unset = MonitorConfig's default
    # (docs/monitor.md). Set here for the launched system, every node a process on one machine:
    stale_timeout_s: 0.5      # 25 samples at 50 Hz: a busy machine's scheduling gaps are not a dropout
    # The predictor's step clock starts when the sequencer has every RELEASED ack, and each arm of
    # the plant when its own actuator reports: in the launched mock system the arms lead the
    # prediction by up to ~0.1 s (acks processed one by one, more when the machine is loaded),
    # inside the progress test's default allowance (progress.lag_s 0.12 s + progress.lag_fraction;
    # docs/monitor.md): raise those to the real spread of another system.
