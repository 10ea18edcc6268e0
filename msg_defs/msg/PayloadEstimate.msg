# The mass in water held at the gripper, as the allocator finds it (docs/simulation.md, "When the
# world is not the model"). Published by allocator_node at its rate on `payload_estimate`.
std_msgs/Header header
# [kg], and its 1-sigma [kg] (0 when it is the plan's prior).
float64 mass_in_water
float64 sigma
# "plan" (the prior: nothing weighed yet), "load_cells" (a weigh hold), "load_cells+observer"
# (the last weigh plus the disturbance observer's drift since), "observer" (rov mode) or
# "lost" (the object fell off: every cable freed at once, allocator_node's /diagnostics says so).
string source
# True while the drums are locked to weigh.
bool weighing
