# Whole-structure configuration: expected (predictor) or measured (sensors / flight software).
std_msgs/Header header     # stamp: time the configuration refers to; frame_id: "structure"
uint32 step_index          # sequence step this configuration belongs to
string step_id
float64 step_progress      # 0..1 along the step's nominal path; NaN when unknown (measured)
ReleaseEnvelope envelope   # expected only: the timing envelope of the step's release (unused when measured)
SquareConfiguration[<=64] squares   # every arm x square loop, arm-major
uint64 auth_counter        # per sender and topic, strictly increasing (replays refused); 0 when authentication is off
uint8[<=64] auth_tag       # sender's Ed25519 signature of the serialized message up to this field (docs/security.md); empty when off
