# One sequencer event (transient_local, reliable, deep queue): what happened and why.
uint8 INFO=0
uint8 WARN=1
uint8 ERROR=2

std_msgs/Header header
uint8 severity
string code                # STEP_STARTED, ARM_SENT, FIRE_SENT, ACK, NACK, ACK_TIMEOUT,
                           # SETTLED, SETTLE_TIMEOUT, DIVERGENCE, HOLD, RESUMED, ABORTED,
                           # COMPLETE, INPUT_REJECTED, ...
uint32 step_index
string step_id
string actuator_id         # empty when not about one actuator
string detail
