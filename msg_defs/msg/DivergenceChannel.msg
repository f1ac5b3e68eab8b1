# Result of one test on one channel of one strip (shape) or of one arm (progress).
uint8 arm
uint8 square               # 1 = innermost; a progress test: the innermost square its release moves
string channel             # shape: inner_fold, outer_fold, strip_rotation, deployed_size, arm_symmetry_*;
                           # progress: fold_progress
string detector            # shape: threshold, chi2, cusum; progress: symmetry, stall, late_start, late_latch
uint8 level                # DivergenceReport level
float64 residual           # shape: measured - nearest admissible, channel units; progress: the arm's fold progress
float64 statistic          # compared with threshold (progress tests: s late, stalled or overdue)
float64 threshold
uint32 persistence         # consecutive samples over threshold
