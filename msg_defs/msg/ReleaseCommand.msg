# Command from the sequencer to one hairpin actuator. A release needs ARM, then FIRE with the
# same arm_token within the actuator's arm window. Only the sequencer publishes this.
uint8 ARM=1
uint8 FIRE=2
uint8 DISARM=3

builtin_interfaces/Time stamp     # when the command was issued
builtin_interfaces/Time expires   # the command is void after this time
string actuator_id                # e.g. "hp1_arm0"
string set_id                     # hairpin set the actuator belongs to, e.g. "set1"
uint32 step_index                 # sequence step that issued it (0-based)
uint8 action                      # ARM, FIRE or DISARM
uint64 command_id                 # strictly increasing per sender; replayed ids are rejected
uint64 arm_token                  # random per ARM; FIRE must repeat the ARM's token
uint8[<=64] auth_tag              # sequencer's Ed25519 signature of the fields above (docs/security.md); empty when auth is off
