# One solve of the cable/thruster allocation QP (inverse kinetostatics).
# Layout note: every float64[] is kept non-empty (one entry per actuator, disabled ones at 0)
# and the variable-length arrays come last, so rosbags' strict CDR decoder and FastCDR agree.

uint8 STATUS_OK = 0
uint8 STATUS_SATURATED = 1
uint8 STATUS_INFEASIBLE_BEST_EFFORT = 2
uint8 STATUS_SAFE_HOLD = 3

std_msgs/Header header

# "hct" (cables + thrusters) or "rov" (thrusters only, cables commanded slack).
string mode
uint8 status
# Human-readable status: "ok", "saturated", "infeasible_best_effort", "safe_hold: <reason>".
string status_text

# Wrench the actuators were asked for and the one they make, world axes, moment about the
# body origin [N, N m].
geometry_msgs/Wrench wrench_wanted
geometry_msgs/Wrench wrench_achieved
# |wrench_wanted - wrench_achieved| [N, N m mixed norm].
float64 wrench_error_norm

# Solver wall time [s] and iteration count.
float64 solve_time
uint32 iterations

string[] cable_names
string[] thruster_names
# Names of the actuators that sit at a bound (min or max) or are disabled.
string[] saturated
string[] disabled

# Cable tensions [N], cable lengths from inverse kinematics [m], thruster forces [N].
float64[] tensions
float64[] cable_lengths
float64[] thrusts
