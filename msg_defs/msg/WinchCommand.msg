# Setpoints for the winches, one entry per cable in the order of `names`.
# A winch in MODE_TENSION tracks `tension` [N] (length is the expected length, used as a guard);
# in MODE_LENGTH it servoes the cable to `length` [m]; MODE_HOLD locks the drum at its current
# length; MODE_SLACK pays out so the cable carries no load.

uint8 MODE_TENSION = 0
uint8 MODE_LENGTH = 1
uint8 MODE_HOLD = 2
uint8 MODE_SLACK = 3

std_msgs/Header header
string[] names
uint8[] mode
float64[] length
float64[] tension
