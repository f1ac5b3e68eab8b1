# Monitor verdict, published at a fixed rate; also the monitor's heartbeat.
uint8 OK=0
uint8 WARN=1
uint8 FATAL=2
uint8 STALE=3              # measurements stopped or too old: no verdict, distinct from FATAL

std_msgs/Header header
uint8 level                # worst over all channels
uint32 step_index
bool step_settled          # the step's end is seen in the measurement and held: every arm latched (a release), within tolerance
float64 measurement_age_s  # age of the newest measurement at publish time
DivergenceChannel[<=512] channels   # results that are not OK (every shape channel when verbose)
float64[4] fold_progress   # per arm: progress of the current release read off the measurement; NaN: none
float64 time_scale         # learned time scale of the envelope in effect (1: nothing learned yet)
string summary
string notes               # reported, not a fault: a latch earlier than the envelope's earliest
uint64 auth_counter        # per sender and topic, strictly increasing (replays refused); 0 when authentication is off
uint8[<=64] auth_tag       # sender's Ed25519 signature of the serialized message up to this field (docs/security.md); empty when off
