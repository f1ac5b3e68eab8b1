# Sequencer state, latched (transient local): the newest always reaches late joiners.
uint8 IDLE=0               # no sequence loaded
uint8 READY=1              # sequence loaded and validated
uint8 RUNNING=2
uint8 AWAITING_CONFIRM=3   # step mode: waiting for an operator to confirm the next step
uint8 HOLD=4               # paused; nothing fires until resumed
uint8 COMPLETE=5
uint8 ABORTED=6            # safe state: fires nothing more
uint8 SAFE_HOLD=7          # restarted with an unacknowledged fire in the journal

uint8 STAGE_NONE=0
uint8 STAGE_COMMANDING=1   # ARM/FIRE or coil command sent, awaiting acknowledgements
uint8 STAGE_SETTLING=2     # waiting for the monitor to report the step settled
uint8 STAGE_DONE=3

std_msgs/Header header
uint8 state
uint8 stage
string sequence_id
string sequence_checksum
uint32 step_index          # current (or next) step, 0-based
uint32 step_count
string step_id
string step_kind           # uncoil, release, tension
bool step_mode
string[] released_sets     # sets fired and acknowledged, in order
float64 step_elapsed_s
string reason              # why HOLD, ABORTED or SAFE_HOLD
uint64 auth_counter        # per sender and topic, strictly increasing (replays refused); 0 when authentication is off
uint8[<=64] auth_tag       # sender's Ed25519 signature of the serialized message up to this field (docs/security.md); empty when off
