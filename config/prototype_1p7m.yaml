# The 1.7 m x 1.7 m, 3-square-loop prototype (paper Sec. V) as ROS parameters shared by every
# node that models the structure (predictor, monitor, structure simulator) and by `deploy-ros`.
# Lengths in metres; squares listed from the innermost. "paper" = a figure of the paper,
# "nominal" = a value chosen here where the paper gives none (change it to the hardware's).
/**:
  ros__parameters:
    structure:
      # Number of square loops; every per-square list below has this many entries.
      n_squares: 3
      # L1 of each square loop. Outer 1.7 m: paper. Inner squares: nominal, 50 mm apart (the gap
      # between the L1 longeron of square k and the L2 longeron of square k+1 when flat), a
      # design choice of ours: the paper gives no spacing. A structure must lie flat: the gap must
      # hold both longerons' flange reach (2 x 14.3 mm nominal, up to 2 x 18.6 mm over the TRAC
      # section's range). In release 1 square 1 lies flat against the folded square 2's wall,
      # which stands where square 2's hairpin fold is: half a fold arc (3.9 mm) and the hairpin
      # placement tolerance (3 mm) inside its flat edge, up to 3 mm more as placed. 50 mm clears
      # that over the whole range of the section and the placement (docs/kinematics.md); the
      # paper's tighter prototype is config/prototype_1p7m_tight.yaml.
      longer_longeron_m: [0.7, 1.2, 1.7]
      # b, strip width (= folded height). Nominal.
      strip_width_m: [0.2, 0.2, 0.2]
      # TRAC longeron section: developed length and subtended angle of each flange (nominal, as the
      # dynamics' laminate; ranges in docs/kinematics.md). They give the flanges' reach from the
      # longeron's line (chord, 14.3 mm) and the length of strip a fold takes (R x 45 deg, 7.9 mm).
      flange_arc_length_m: 0.016
      flange_subtended_angle_rad: 1.6
      # Constrained (hairpin) fold of each square, normalized as in the paper's Fig. 11:
      # 0 = strip centre, 1 = tip of the shorter longeron (L2/2); beyond 1 the fold crosses the
      # diagonal batten and bends it. The placement `deploy-ros plan` makes: as far out as the
      # fold goes with its whole arc on the L2 longeron wherever within its placement tolerance
      # the hairpin sits (centre half an arc plus 3 mm inside the tip), so that no batten bends
      # (smallest envelope and connector distances). A hairpin of clamp length c clamps the end
      # panel on the diagonal plane from the fold outward: the fold forms at its inner edge.
      fold_location: [0.95382, 0.98268, 0.98934]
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
      # Safety factor on the longerons' peak fold moment against the moment a bent diagonal
      # batten puts on them (buckling of the strips, paper Sec. V). Nominal.
      batten_moment_safety_factor: 1.5
      # How far from where it is placed a hairpin may end up along its longeron: placed by hand,
      # +-3 mm (nominal). The planner keeps the fold's arc off the batten over all of it.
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
