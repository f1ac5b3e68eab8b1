# State of the coil mechanism, published periodically.
uint8 IDLE=0
uint8 UNCOILING=1
uint8 EXTENDED=2
uint8 TENSIONING=3
uint8 TENSIONED=4
uint8 STOPPED=5
uint8 JAMMED=6

builtin_interfaces/Time stamp
uint8 state
float64 drum_angle_rad     # uncoiled drum angle
float64 extension          # 0 = coiled, 1 = fully extended star
float64 rate_rad_s
bool brake_engaged
float64 cord_tension_n
uint64 last_command_id
uint64 last_rejected_command_id
string fault               # empty unless JAMMED
uint64 auth_counter        # per sender and topic, strictly increasing (replays refused); 0 when authentication is off
uint8[<=64] auth_tag       # sender's Ed25519 signature of the serialized message up to this field (docs/security.md); empty when off
