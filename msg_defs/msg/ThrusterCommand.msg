# Force setpoints for the thrusters, in the order of `names` [N].
# Positive force pushes the vehicle along the thruster's configured direction.
std_msgs/Header header
string[] names
float64[] force
