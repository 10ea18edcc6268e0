# The static capacity at the estimated pose for the actuators allocator_node believes healthy
# (hct_rov_control.capacity: hyperplane shifting on the available wrench set). Published by
# allocator_node on `capacity` at `capacity_rate`; the same figures are on /diagnostics.
std_msgs/Header header
# The largest and smallest mass in water the actuators hold statically at the gripper [kg]
# (every corner of `capacity.margin` held too); NaN when none is held.
float64 max_payload_kg
float64 min_payload_kg
# The payload believed at the gripper now [kg], and max_payload_kg minus it [kg].
float64 payload_kg
float64 spare_kg
# The capacity margin at payload_kg [N, N m taken alike]: the distance from the wrench the
# payload needs to the nearest facet of the available wrench set; negative outside it.
float64 margin
# The actuators at a bound when carrying max_payload_kg, as "name:max" or "name:min".
string[] limiting
# The actuators left out: declared failed, disabled, or the cables in rov mode.
string[] lost
