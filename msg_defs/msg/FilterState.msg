# The estimator's state filter at one estimate: what it carries beyond the pose and twist of
# the `odom` message of the same stamp, so that `hct-rov replay` can go on from that estimate
# exactly (docs/replay.md). Published by estimator_node on `filter_state` with
# `estimated_pose` (at `pose_rate`) while `state_filter.enabled` is true.
std_msgs/Header header
# The unmodelled acceleration the filter has learned, world axes [m/s^2, m/s^2, m/s^2,
# rad/s^2, rad/s^2, rad/s^2].
float64[6] bias
# The covariance: per world axis (x, y, z, rx, ry, rz) the 3 x 3 block of [position, velocity,
# bias], row-major (SI units of those).
float64[54] covariance
# The forward-kinetostatics pose the next estimate warm-starts from [x, y, z (m), rotation
# vector (rad)] in the header's frame.
float64[6] kinetostatic_pose
