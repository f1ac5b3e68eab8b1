# Periodic and on-change state of one hairpin actuator.
uint8 SAFE=0
uint8 ARMED=1
uint8 FIRING=2
uint8 RELEASED=3
uint8 FAULT=4

builtin_interfaces/Time stamp
string actuator_id
string set_id
uint8 state
uint64 last_command_id     # last command id accepted
string fault               # empty unless state is FAULT
uint64 auth_counter        # per sender and topic, strictly increasing (replays refused); 0 when authentication is off
uint8[<=64] auth_tag       # sender's Ed25519 signature of the serialized message up to this field (docs/security.md); empty when off
