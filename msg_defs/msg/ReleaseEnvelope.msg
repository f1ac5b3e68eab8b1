# When the arms of the current release may start and latch: the predictor's timing envelope,
# streamed with the expected configuration. Limits count from each arm's own release: by
# latest_start_s its fold progress must reach STARTED_PROGRESS, by latest_latch_s LATCHED_PROGRESS.
float64 STARTED_PROGRESS=0.02   # an arm is moving from this fold progress on
float64 LATCHED_PROGRESS=0.98   # an arm is latched from this fold progress on (within sensor bias of flat)

builtin_interfaces/Time[4] release_stamps  # per arm: when its hairpin released; 0 = not (yet) released
float64 latest_start_s         # s after its release; inf: no limit (no release in this step)
float64 earliest_latch_s       # a latch sooner than this after the release is early: reported, not a fault
float64 predicted_latch_s      # the prediction's own time to latch; 0: no release in this step
float64 latest_latch_s         # s after its release; inf: no limit
float64 time_scale             # learned from the releases seen: observed / model time (1: none seen)
float64 arm_spread             # learned: half the range of the arms' latch times over their median
uint32 releases_learned        # how many releases the learned figures come from
