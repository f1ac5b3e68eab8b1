# Command to the coil (uncoiling) mechanism.
uint8 UNCOIL=1             # uncoil at rate_rad_s up to target_extension
uint8 STOP=2               # stop and engage the brake
uint8 TENSION_CORDS=3      # tension the diagonal cords to tension_n
uint8 RELEASE_BRAKE=4

builtin_interfaces/Time stamp
builtin_interfaces/Time expires
uint64 command_id          # strictly increasing per sender
uint32 step_index
uint8 action
float64 rate_rad_s         # UNCOIL: drum rate, > 0
float64 target_extension   # UNCOIL: 0..1 of full extension
float64 tension_n          # TENSION_CORDS: cord tension set point, N
uint8[<=64] auth_tag              # sequencer's Ed25519 signature of the fields above (docs/security.md); empty when auth is off
