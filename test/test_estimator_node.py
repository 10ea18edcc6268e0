"""estimator_node with mock_hardware_node: estimated_pose against ground_truth, degraded inputs."""

from __future__ import annotations

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseWithCovarianceStamped
from nav_msgs.msg import Odometry

from hct_rov_msgs.msg import ThrusterCommand, WinchCommand


def test_estimate_follows_the_mock_hardware(processes, peer, lirmm):
    hw = processes.node('hct_rov_sim.mock_hardware_node', '-r', '__ns:=/hct_rov')
    est = processes.node('hct_rov_control.nodes.estimator_node', '-r', '__ns:=/hct_rov')
    n = peer.node
    poses, truth, diags = [], [], []
    n.create_subscription(PoseWithCovarianceStamped, '/hct_rov/estimated_pose', poses.append, 50)
    n.create_subscription(Odometry, '/hct_rov/ground_truth', truth.append, 50)
    n.create_subscription(DiagnosticArray, '/diagnostics', diags.append, 100)
    pub_t = n.create_publisher(ThrusterCommand, '/hct_rov/thrusters/command', 10)
    pub_w = n.create_publisher(WinchCommand, '/hct_rov/winches/command', 10)
    # 30 N on every cable, balanced by the vertical thrusters pushing down: a still vehicle.
    up = 4 * 30.0 * 0.667
    thrust = ThrusterCommand(names=list(lirmm.thrusters.names),
                             force=[0.0] * 4 + [-up / 4] * 4)
    winch = WinchCommand(names=list(lirmm.cables.names), mode=[WinchCommand.MODE_TENSION] * 4,
                         length=[3.06] * 4, tension=[30.0] * 4)
    n.create_timer(0.02, lambda: (pub_t.publish(thrust), pub_w.publish(winch)))
    assert peer.spin_until(lambda: len(poses) > 20, timeout=40), est.stderr
    peer.spin_for(1.0)
    p = poses[-1].pose.pose.position
    q = truth[-1].pose.pose.position
    err = np.linalg.norm([p.x - q.x, p.y - q.y, p.z - q.z])
    assert err < 0.01, err
    cov = np.array(poses[-1].pose.covariance).reshape(6, 6)
    assert np.all(np.diag(cov) > 0) and np.sqrt(cov[0, 0]) < 0.01
    assert hw.poll() is None and est.poll() is None


def test_estimator_says_what_is_missing_and_keeps_running(processes, peer):
    est = processes.node('hct_rov_control.nodes.estimator_node', '-r', '__ns:=/hct_rov')
    diags = []
    peer.node.create_subscription(DiagnosticArray, '/diagnostics', diags.append, 100)
    assert peer.spin_until(lambda: any('winches/encoders and winches/load_cells missing' in
                                       s.message for d in diags for s in d.status), timeout=30)
    assert est.poll() is None
