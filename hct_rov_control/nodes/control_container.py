"""control_container: estimator_node, allocator_node and trajectory_node in one process, on
one executor (ROS 2 composition, as an rclcpp_components container does for C++ nodes).

    ros2 run hct_rov control_container --ros-args --params-file config/lirmm_pool.yaml \\
        -r __ns:=/hct_rov [-p mission_file:=...]

Each node keeps its name, parameters, topics, services and action: to the rest of the graph
(the driver, RViz, `ros2 param`, a bag) nothing changes. What changes is the cost: a winch
sample is estimated, allocated and commanded in one wake-up of one process rather than three,
which on a small computer is most of the control side's CPU and latency (docs/benchmarks.md).

Parameters come from the params file (its `/**` block, or blocks per node name); a `-p`
override on the command line reaches every node of the process, as rcl applies it.
"""

from __future__ import annotations

# First, before the seconds of imports below: a Ctrl-C during them stops the node.
from hct_rov_control.nodes.stop import catch_stop_signals_early

catch_stop_signals_early(__name__, 'control_container')

from hct_rov_control.nodes.allocator_node import AllocatorNode
from hct_rov_control.nodes.common import run
from hct_rov_control.nodes.estimator_node import EstimatorNode
from hct_rov_control.nodes.trajectory_node import TrajectoryNode

#: The nodes it runs, in their start order (the estimator first: the others wait for it).
NODES = (EstimatorNode, AllocatorNode, TrajectoryNode)


def main(args=None) -> None:
    run(NODES, args)


if __name__ == '__main__':
    main()
