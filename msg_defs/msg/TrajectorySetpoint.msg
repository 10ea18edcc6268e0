# A reference sample of the planned trajectory. Twist and accel are in world axes
# (frame_id of the header), linear first, angular second [m/s, rad/s, m/s^2, rad/s^2].
std_msgs/Header header
geometry_msgs/Pose pose
geometry_msgs/Twist twist
geometry_msgs/Accel accel
# Progress through the current segment in [0, 1], and the segment index in the mission.
float64 progress
uint32 segment
# True when the trajectory has arrived and is holding its last pose.
bool holding
# Time since the running plan (the mission, or the latest goal) began [s]; negative while a
# mission waits for its start.
float64 time_from_start
# The mass in water the running plan has at the gripper at this instant [kg] (its ramps
# included); negative (the default) when the plan has no payload events. Nodes apply it from
# here when it is set, so that every one of them changes payload at the same instant.
float64 payload_kg -1.0
# The share [0, 1] of the plan's object the gripper holds at this instant (its ramps included),
# whether or not the plan knows the object's mass; negative when the plan has no payload
# events. Between 0 and 1 the object's weight is being transferred: the allocator may weigh
# it (control.weigh_payload), and the mock hardware hangs that share of its true object.
float64 payload_fraction -1.0
# The rates of the two above at this instant [kg/s, 1/s]: a ramp's slope, 0 outside ramps. A
# node acting later than the stamp (the allocator, a period and a hop after it) advances them.
float64 payload_kg_rate 0.0
float64 payload_fraction_rate 0.0
