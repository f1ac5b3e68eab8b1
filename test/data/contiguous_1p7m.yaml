# The structure file the project shipped before its squares were spaced: inner squares contiguous
# (L2 of square k+1 = L1 of square k), so neighbouring longerons lie on one line even when flat.
# Kept as an input every reader must refuse (it cannot lie flat), in today's format.
/**:
  ros__parameters:
    structure:
      # Number of square loops; every per-square list below has this many entries.
      n_squares: 3
      # L1 of each square loop. Outer 1.7 m: paper. Inner squares: nominal, contiguous loops of
      # width b (L2 of square k+1 = L1 of square k), leaving a 0.5 m central opening.
      longer_longeron_m: [0.9, 1.3, 1.7]
      # b, strip width (= folded height). Nominal.
      strip_width_m: [0.2, 0.2, 0.2]
      flange_arc_length_m: 0.016
      flange_subtended_angle_rad: 1.6
      # Constrained (hairpin) fold of each square, normalized as in the paper's Fig. 11:
      # 0 = strip centre, 1 = tip of the shorter longeron (L2/2). The placement `deploy-ros plan`
      # chooses: as far out as the admissible region allows (smallest envelope and connector
      # distances) without the fold crossing, and bending, the diagonal batten.
      fold_location: [1.0, 1.0, 1.0]
      # Optional inner folds released in an earlier step (partial deployment); < 0 = none.
      inner_fold_location: [-1.0, -1.0, -1.0]
      # j_s, distance between the two strip-cord connectors on each diagonal batten. Nominal:
      # connectors close together (the paper: a larger spacing stretches the cords more).
      joint_spacing_m: 0.02
      # z of the diagonal cords' attachment point O on the central axis above the outer-edge
      # plane: the top of the folded structure (h/b = 1), as the paper's 2-step design.
      attachment_height_m: 0.2
      # Squares released together, innermost first: the paper's 2-step scheme.
      release_scheme: "1|2,3"
    # Design limits and sequence settings for `deploy-ros plan` (all nominal).
    planning:
      # Height the deployment mechanism leaves for the unfolding structure.
      envelope_height_m: 0.3
      # Stretch a cord may take beyond its flat length (cord and connector compliance).
      cord_tolerance_m: 0.01
      # Squares one release may free at once; more is an uncontrolled deployment.
      max_squares_per_release: 2
      batten_moment_safety_factor: 1.5
      hairpin_placement_tolerance_m: 0.003
      # The sequence file it writes.
      sequence_id: sspp-1p7m-3sq
      uncoil_rate_rad_s: 0.5
      uncoil_ack_timeout_s: 2.0
      uncoil_settle_timeout_s: 120.0
      release_ack_timeout_s: 1.0
      release_settle_timeout_s: 10.0
      tension_n: 3.0
      tension_ack_timeout_s: 2.0
      tension_settle_timeout_s: 20.0
