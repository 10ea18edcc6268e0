# Force setpoints for the thrusters, in the order of `names` [N].
# Positive force pushes the vehicle along the thruster's configured direction.
std_msgs/Header header
# The stamp of the sensor sample whose estimate these commands answer: the estimate's header
# stamp, which is the winch sample's with estimator_node's step_on "arrival" or "sensors"
# (zero: no estimate, as in a safe hold before the first one). header.stamp is when the
# commands were issued; the difference is the suite's latency from sensing to commanding.
builtin_interfaces/Time sample_stamp
string[] names
float64[] force
