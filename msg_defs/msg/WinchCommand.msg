# Setpoints for the winches, one entry per cable in the order of `names`.
# A winch in MODE_TENSION tracks `tension` [N] (length is the expected length, used as a guard);
# in MODE_LENGTH it servoes the cable to `length` [m]; MODE_HOLD locks the drum at its current
# length; MODE_SLACK pays out so the cable carries no load.

uint8 MODE_TENSION = 0
uint8 MODE_LENGTH = 1
uint8 MODE_HOLD = 2
uint8 MODE_SLACK = 3

std_msgs/Header header
# The stamp of the sensor sample whose estimate these commands answer: the estimate's header
# stamp, which is the winch sample's with estimator_node's step_on "arrival" or "sensors"
# (zero: no estimate, as in a safe hold before the first one). header.stamp is when the
# commands were issued; the difference is the suite's latency from sensing to commanding.
builtin_interfaces/Time sample_stamp
string[] names
uint8[] mode
float64[] length
float64[] tension
