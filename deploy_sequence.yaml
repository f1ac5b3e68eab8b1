# Deployment sequence, written by deploy_ros.sequencing.write_sequence.
# The checksum covers the `sequence` mapping: any edit needs a new checksum.
sequence:
  id: sspp-1p7m-3sq-1-23
  description: 'written by deploy-ros plan: release scheme 1|2,3'
  actuators:
    set1: [set1_arm0, set1_arm1, set1_arm2, set1_arm3]
    set2: [set2_arm0, set2_arm1, set2_arm2, set2_arm3]
  steps:
  - {id: uncoil, kind: uncoil, rate_rad_s: 0.5, ack_timeout_s: 2.0, settle_timeout_s: 120.0}
  - id: release_set1
    kind: release
    set: set1
    squares: [1]
    ack_timeout_s: 1.0
    settle_timeout_s: 10.0
  - id: release_set2
    kind: release
    set: set2
    squares: [2, 3]
    ack_timeout_s: 1.0
    settle_timeout_s: 10.0
  - {id: tension, kind: tension, tension_n: 3.0, ack_timeout_s: 2.0, settle_timeout_s: 20.0}
checksum: sha256:ce6503e39bee25205be17413bdb12034c8866be38a2fd81123dd127220147498
