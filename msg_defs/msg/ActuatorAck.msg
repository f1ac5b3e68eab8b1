# Acknowledgement of one ReleaseCommand by the actuator it named.
uint8 ACCEPTED=0           # ARM or DISARM done
uint8 RELEASED=1           # FIRE done: the hairpin is out
uint8 ALREADY_RELEASED=2   # FIRE for a hairpin already out: nothing was done
uint8 REJECTED=3           # invalid, unauthenticated, expired, replayed or out of order
uint8 FAILED=4             # accepted but the mechanism failed

builtin_interfaces/Time stamp
string actuator_id
uint64 command_id          # the command acknowledged
uint8 action               # ReleaseCommand action acknowledged
uint8 result
string reason              # empty when result is ACCEPTED or RELEASED
uint64 auth_counter        # per sender and topic, strictly increasing (replays refused); 0 when authentication is off
uint8[<=64] auth_tag       # sender's Ed25519 signature of the serialized message up to this field (docs/security.md); empty when off
