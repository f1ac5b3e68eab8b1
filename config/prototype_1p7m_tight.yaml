# The 1.7 m prototype spaced as tightly as it lies flat: inner squares 30 mm apart, 1.3 mm more
# than the two flanges' reach (2 x 14.3 mm). A model of the paper's prototype as Sec. V found it:
# with the hairpins placed as far out as their folds go unbent, the inner square meets the folded
# middle square's wall in release 1 and stops short of flat (docs/kinematics.md). `deploy-ros plan
# --search` moves hairpin set 2 beyond the L2 tips, as the paper did, which bends the diagonal
# battens. Everything else as config/prototype_1p7m.yaml.
/**:
  ros__parameters:
    structure:
      # Number of square loops; every per-square list below has this many entries.
      n_squares: 3
      # L1 of each square loop: outer 1.7 m (paper), inner squares 30 mm apart when flat.
      longer_longeron_m: [0.78, 1.24, 1.7]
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
      # the hairpin sits (centre half an arc plus 3 mm inside the tip), so that no batten bends.
      fold_location: [0.96354, 0.9835, 0.98934]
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
