# An as-built structure for the structure simulator (`plant_structure_file`), not a design: the
# default 1.7 m prototype (config/prototype_1p7m.yaml) with square 2 built 40 mm smaller, so that
# squares 1 and 2 are 30 mm apart when flat, as in the paper's prototype
# (config/prototype_1p7m_tight.yaml): 1.3 mm more than the two flanges' reach, less than the
# half fold arc and placement tolerance (3.9 + 3 mm) by which square 2's folded wall stands
# inside its flat edge (docs/kinematics.md). Its hairpins are where the planner puts them on it
# (half a fold arc and 3 mm inside each L2 tip). In release 1 square 1 meets square 2's folded
# wall at 0.839 of its progress (flat it would overlap it by 5.6 mm) and stays there; once set 2 is released it
# completes with squares 2 and 3 (the clearance along release 2 allows it). Run against the
# default flight configuration, the sequencer must not release set 2: the monitor sees square 1
# stop short of flat. In the star it differs from the default only in square 2's deployed size
# (0.0025, half the sensor bias spec), which the monitor does not flag (docs/monitor.md).
/**:
  ros__parameters:
    structure:
      n_squares: 3
      # L1 of each square loop: square 2 40 mm smaller than the default's 1.2 m.
      longer_longeron_m: [0.7, 1.16, 1.7]
      strip_width_m: [0.2, 0.2, 0.2]
      flange_arc_length_m: 0.016
      flange_subtended_angle_rad: 1.6
      # As planned for these sizes: half a fold arc and the placement tolerance inside each L2 tip.
      fold_location: [0.95382, 0.98177, 0.98934]
      inner_fold_location: [-1.0, -1.0, -1.0]
      joint_spacing_m: 0.02
      attachment_height_m: 0.2
      release_scheme: "1|2,3"
