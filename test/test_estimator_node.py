"""estimator_node with mock_hardware_node: estimated_pose against ground_truth, degraded inputs."""

from __future__ import annotations

import re
import signal
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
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
    # Both streams: on a loaded machine the peer may hear one topic a while before the other.
    assert peer.spin_until(lambda: len(poses) > 20 and len(truth) > 20, timeout=40), est.stderr
    peer.spin_for(1.0)
    p = poses[-1].pose.pose.position
    q = truth[-1].pose.pose.position
    err = np.linalg.norm([p.x - q.x, p.y - q.y, p.z - q.z])
    assert err < 0.01, err
    cov = np.array(poses[-1].pose.covariance).reshape(6, 6)
    assert np.all(np.diag(cov) > 0) and np.sqrt(cov[0, 0]) < 0.01
    assert hw.poll() is None and est.poll() is None


def test_estimator_says_what_is_missing_and_keeps_running(processes, peer):
    """No driver (not started yet, or not running): /diagnostics warns that the estimate waits
    for the first winch samples, and says no sensor went out (none was ever in)."""
    est = processes.node('hct_rov_control.nodes.estimator_node', '-r', '__ns:=/hct_rov')
    diags = []
    peer.node.create_subscription(DiagnosticArray, '/diagnostics', diags.append, 100)
    waiting = 'starting: waiting for the first winches/encoders and winches/load_cells samples'
    assert peer.spin_until(lambda: any(s.message == waiting and s.level == DiagnosticStatus.WARN
                                       for d in diags for s in d.status), timeout=30)
    peer.spin_for(0.5)
    assert not any('left out' in s.message for d in diags for s in d.status)
    assert est.poll() is None


def test_a_late_subscriber_gets_the_robot_description_within_a_second(processes, peer, lirmm):
    """robot_description is latched (transient local, as robot_state_publisher has it): a
    subscriber that joins after estimator_node published it gets the model's URDF within
    1 s of matching."""
    import time

    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    from hct_rov_control.urdf import urdf

    est = processes.node('hct_rov_control.nodes.estimator_node', '-r', '__ns:=/hct_rov')
    diags = []
    peer.node.create_subscription(DiagnosticArray, '/diagnostics', diags.append, 100)
    assert peer.spin_until(lambda: diags, timeout=30), est.stderr  # it runs: published
    got = []
    qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
    sub = peer.node.create_subscription(String, '/hct_rov/robot_description', got.append, qos)
    assert peer.spin_until(lambda: sub.get_publisher_count() > 0, timeout=20)
    matched = time.monotonic()
    assert peer.spin_until(lambda: got, timeout=1.0)
    assert time.monotonic() - matched <= 1.0
    assert got[0].data == urdf(lirmm)


def test_the_frames_reach_a_late_subscriber_as_tf2_sends_them(processes, peer, lirmm):
    """Beside the mock, a subscriber that joins late gets /tf_static within 1 s (latched:
    each anchor in `pool`, each attachment, thruster and the gripper on `base_link`, at the
    model's places), and `pool -> base_link` on /tf for 99 % or more of the estimates, each
    the estimate's pose at the estimate's stamp; the mock adds the truth as
    `base_link_truth`."""
    import time

    from tf2_msgs.msg import TFMessage

    from hct_rov_control.nodes.frames import TF_QOS, TF_STATIC_QOS

    hw, est, poses, truth, diags, encoders = estimator_beside_the_mock(processes, peer)
    static, tf, odom = [], [], []
    sub = peer.node.create_subscription(TFMessage, '/tf_static', static.append, TF_STATIC_QOS)
    assert peer.spin_until(lambda: sub.get_publisher_count() > 0, timeout=20)
    matched = time.monotonic()
    assert peer.spin_until(lambda: static, timeout=1.0)
    assert time.monotonic() - matched <= 1.0
    placed = {t.child_frame_id: (t.header.frame_id, t.transform.translation)
              for t in static[0].transforms}
    for cable, anchor, point in zip(lirmm.cables.names, lirmm.cables.anchors,
                                    lirmm.cables.attachments):
        parent, p = placed[f'{cable}_anchor']
        assert parent == 'pool' and np.allclose([p.x, p.y, p.z], anchor)
        parent, p = placed[f'{cable}_attachment']
        assert parent == 'base_link' and np.allclose([p.x, p.y, p.z], point)
    for name, position in zip(lirmm.thrusters.names, lirmm.thrusters.positions):
        parent, p = placed[name]
        assert parent == 'base_link' and np.allclose([p.x, p.y, p.z], position)
    assert placed['gripper'][0] == 'base_link'
    peer.node.create_subscription(TFMessage, '/tf', tf.append, TF_QOS)
    peer.node.create_subscription(Odometry, '/hct_rov/odom', odom.append, 200)
    peer.spin_for(3.0)
    ours = {(t.header.stamp.sec, t.header.stamp.nanosec): t for m in tf for t in m.transforms
            if t.child_frame_id == 'base_link' and t.header.frame_id == 'pool'}
    both = [o for o in odom[10:-10] if (o.header.stamp.sec, o.header.stamp.nanosec) in ours]
    assert len(odom) > 200 and len(both) >= 0.99 * len(odom[10:-10]), (len(both), len(odom))
    for o in both[::20]:
        t = ours[(o.header.stamp.sec, o.header.stamp.nanosec)].transform
        p = o.pose.pose.position
        assert (t.translation.x, t.translation.y, t.translation.z) == (p.x, p.y, p.z)
    assert any(t.child_frame_id == 'base_link_truth' for m in tf for t in m.transforms)


def estimator_beside_the_mock(processes, peer):
    """The mock and estimator_node, once the estimate follows: both processes, and what the
    peer heard of estimated_pose, ground_truth, /diagnostics and the encoders."""
    from sensor_msgs.msg import JointState

    hw = processes.node('hct_rov_sim.mock_hardware_node', '-r', '__ns:=/hct_rov')
    est = processes.node('hct_rov_control.nodes.estimator_node', '-r', '__ns:=/hct_rov')
    n = peer.node
    poses, truth, diags, encoders = [], [], [], []
    n.create_subscription(PoseWithCovarianceStamped, '/hct_rov/estimated_pose', poses.append, 50)
    n.create_subscription(Odometry, '/hct_rov/ground_truth', truth.append, 50)
    n.create_subscription(DiagnosticArray, '/diagnostics', diags.append, 200)
    n.create_subscription(JointState, '/hct_rov/winches/encoders', encoders.append, 50)
    # Both streams it reads: the peer may hear one topic a while before the other.
    assert peer.spin_until(lambda: len(poses) > 20 and encoders and truth, timeout=40), \
        est.stderr
    return hw, est, poses, truth, diags, encoders


def test_a_sample_stamped_in_the_past_is_dropped_and_reported(processes, peer, lirmm):
    """A stray encoder message stamped 1 s back (a replayed bag, a confused driver) is refused
    with the reason; the estimate keeps following the good samples."""
    from sensor_msgs.msg import JointState

    hw, est, poses, truth, diags, encoders = estimator_beside_the_mock(processes, peer)
    n = peer.node
    pub = n.create_publisher(JointState, '/hct_rov/winches/encoders', 10)
    stale = encoders[-1]
    stale.header.stamp.sec -= 1
    stale.position = [v + 0.5 for v in stale.position]  # half a metre off: it would show
    for _ in range(5):
        pub.publish(stale)
        peer.spin_for(0.02)
    assert peer.spin_until(lambda: any('winches/encoders: stamp went back' in s.message
                                       for d in diags for s in d.status), timeout=10)
    peer.spin_for(0.5)
    p, q = poses[-1].pose.pose.position, truth[-1].pose.pose.position
    assert np.linalg.norm([p.x - q.x, p.y - q.y, p.z - q.z]) < 0.01
    assert hw.poll() is None and est.poll() is None


@pytest.mark.parametrize('bad', ['pressure 0 Pa', 'imu at roll pi', 'encoders from the future'])
def test_an_implausible_or_future_sample_is_dropped_and_reported(processes, peer, lirmm, bad):
    """A stranger on the sensor topics, beside the mock: a pressure of 0 Pa (11.3 m high), a
    valid IMU quaternion at roll pi, encoders stamped 1000 s ahead with the lengths half a
    metre off. Each is refused with its reason, and the estimate keeps following the truth
    within 1 cm (either made it diverge 0.4-1.4 m)."""
    from sensor_msgs.msg import FluidPressure, Imu, JointState

    hw, est, poses, truth, diags, encoders = estimator_beside_the_mock(processes, peer)
    n = peer.node
    if bad == 'pressure 0 Pa':
        pub, msg, said = n.create_publisher(FluidPressure, '/hct_rov/pressure', 10), \
            FluidPressure(fluid_pressure=0.0), 'pressure: sample dropped: pressure: 0 Pa'
    elif bad == 'imu at roll pi':
        msg = Imu()
        msg.orientation.x, msg.orientation.w = 1.0, 0.0  # roll pi
        pub, said = n.create_publisher(Imu, '/hct_rov/imu', 10), 'attitude tilted 180 deg'
    else:
        msg = encoders[-1]
        msg.position = [v + 0.5 for v in msg.position]
        pub, said = n.create_publisher(JointState, '/hct_rov/winches/encoders', 10), \
            "ahead of this node's clock (beyond 0.1 s); sample dropped"
    for _ in range(20):
        msg.header.stamp = n.get_clock().now().to_msg()
        if bad == 'encoders from the future':
            msg.header.stamp.sec += 1000
        pub.publish(msg)
        peer.spin_for(0.02)
    messages = lambda: [s.message for d in diags for s in d.status]  # noqa: E731
    assert peer.spin_until(lambda: any(said in m for m in messages()), timeout=10), messages()
    # The future stamp was never the topic's latest: no genuine sample went back from it.
    adopted = [m for m in messages() if (found := re.search(r'stamp went back from ([\d.]+) s', m))
               and float(found.group(1)) > time.time() + 100.0]
    assert adopted == [], adopted
    peer.spin_for(0.5)
    p, q = poses[-1].pose.pose.position, truth[-1].pose.pose.position
    assert np.linalg.norm([p.x - q.x, p.y - q.y, p.z - q.z]) < 0.01
    assert hw.poll() is None and est.poll() is None


def hanging_samples(lirmm):
    """The encoders' and load cells' JointStates of a vehicle hanging still at home on 100 N a
    cable (the lengths those tensions stretch to), unstamped."""
    from sensor_msgs.msg import JointState

    from hct_rov_control.kinematics import cable_geometry
    from hct_rov_sim.actuators import Winches, WinchSettings

    tensions = np.full(lirmm.m, 100.0)
    lengths = Winches.initial_lengths(cable_geometry(lirmm, lirmm.home).lengths, tensions,
                                      WinchSettings())
    names = list(lirmm.cables.names)
    return (JointState(name=names, position=[float(v) for v in lengths]),
            JointState(name=names, effort=[float(v) for v in tensions]))


def estimator_on_winch_samples(processes, peer):
    """estimator_node alone, the odom it publishes, and the peer's publishers of the winch
    sample topics."""
    from sensor_msgs.msg import JointState

    est = processes.node('hct_rov_control.nodes.estimator_node', '-r', '__ns:=/hct_rov')
    odoms = []
    peer.node.create_subscription(Odometry, '/hct_rov/odom', odoms.append, 100)
    return (est, odoms,
            peer.node.create_publisher(JointState, '/hct_rov/winches/encoders', 10),
            peer.node.create_publisher(JointState, '/hct_rov/winches/load_cells', 10))


def test_each_winch_sample_is_estimated_once_stamped_with_its_stamp(processes, peer, lirmm):
    """The default step_on "arrival": an estimate as soon as the encoders and the load cells of
    one stamp are both in, stamped with it (the IMU and pressure are optional); a lone encoder
    sample, or a repeat, gives none."""
    est, odoms, pub_enc, pub_cells = estimator_on_winch_samples(processes, peer)
    n = peer.node
    sent = []

    def sample(encoders_too: bool = True, cells_too: bool = True):
        stamp = n.get_clock().now().to_msg()
        sent.append(stamp.sec * 1_000_000_000 + stamp.nanosec)
        enc, cells = hanging_samples(lirmm)
        enc.header.stamp = cells.header.stamp = stamp
        if encoders_too:
            pub_enc.publish(enc)
        if cells_too:
            pub_cells.publish(cells)
        return enc, cells

    timer = n.create_timer(0.05, sample)
    assert peer.spin_until(lambda: len(odoms) >= 5, timeout=30), est.stderr
    timer.cancel()
    peer.spin_for(0.2)
    stamps = [o.header.stamp.sec * 1_000_000_000 + o.header.stamp.nanosec for o in odoms]
    assert len(stamps) == len(set(stamps)) and set(stamps) <= set(sent)
    seen = len(odoms)
    enc, _ = sample(cells_too=False)  # the encoders alone: not a sample yet
    peer.spin_for(0.3)
    assert len(odoms) == seen
    pub_enc.publish(enc)  # a repeat
    peer.spin_for(0.1)
    assert len(odoms) == seen
    _, cells = hanging_samples(lirmm)
    cells.header.stamp = enc.header.stamp
    pub_cells.publish(cells)  # now complete: estimated at once, with the sample's stamp
    assert peer.spin_until(lambda: len(odoms) == seen + 1, timeout=5)
    assert odoms[-1].header.stamp == enc.header.stamp
    p = odoms[-1].pose.pose.position
    assert np.linalg.norm([p.x, p.y, p.z] - lirmm.home[:3]) < 0.05
    assert est.poll() is None


def test_a_driver_clock_that_restarts_is_followed_after_the_stamp_guard(processes, peer, lirmm):
    """The winch driver's stamps jump 10 s back and stay there (its clock restarted): the
    samples are refused at first, then, after twice input_timeout, estimated again on the new
    timeline, one estimate per sample."""
    est, odoms, pub_enc, pub_cells = estimator_on_winch_samples(processes, peer)
    n = peer.node
    offset = {'s': 0}

    def sample():
        stamp = n.get_clock().now().to_msg()
        stamp.sec -= offset['s']
        enc, cells = hanging_samples(lirmm)
        enc.header.stamp = cells.header.stamp = stamp
        pub_enc.publish(enc)
        pub_cells.publish(cells)

    n.create_timer(0.05, sample)
    assert peer.spin_until(lambda: len(odoms) >= 5, timeout=30), est.stderr
    offset['s'] = 10
    jumped = n.get_clock().now().nanoseconds - 5_000_000_000
    back = lambda: [o for o in odoms  # noqa: E731
                    if o.header.stamp.sec * 1_000_000_000 + o.header.stamp.nanosec < jumped]
    assert peer.spin_until(lambda: len(back()) >= 5, timeout=10), est.stderr
    stamps = [o.header.stamp.sec * 1_000_000_000 + o.header.stamp.nanosec for o in back()]
    assert stamps == sorted(set(stamps))  # one per sample, in order, on the new timeline
    assert est.poll() is None


def test_a_cable_flickering_slack_is_one_warning_in_the_log(processes, peer, lirmm):
    """A cable held at 3 N reads below the 0.5 N slack threshold in about one load-cell sample
    in ten (2 N of noise): /diagnostics says slack_cable_excluded at every such step; the log
    says it once, naming the cable (after the start's transient, in which others were slack
    too), and does not flip back to "ok" while it flickers on."""
    processes.node('hct_rov_sim.mock_hardware_node', '-r', '__ns:=/hct_rov')
    est = processes.node('hct_rov_control.nodes.estimator_node', '-r', '__ns:=/hct_rov')
    n = peer.node
    steps, slack = [], []  # odom: one a step
    n.create_subscription(Odometry, '/hct_rov/odom', steps.append, 200)
    n.create_subscription(DiagnosticArray, '/diagnostics', lambda d: slack.extend(
        s for s in d.status if s.name.endswith('estimator_node')
        and s.message == 'slack_cable_excluded'), 100)
    pub_t = n.create_publisher(ThrusterCommand, '/hct_rov/thrusters/command', 10)
    pub_w = n.create_publisher(WinchCommand, '/hct_rov/winches/command', 10)
    tensions = [30.0, 30.0, 30.0, 3.0]
    up = sum(tensions) * 0.667
    thrust = ThrusterCommand(names=list(lirmm.thrusters.names),
                             force=[0.0] * 4 + [-up / 4] * 4)
    winch = WinchCommand(names=list(lirmm.cables.names), mode=[WinchCommand.MODE_TENSION] * 4,
                         length=[3.06] * 4, tension=tensions)
    n.create_timer(0.02, lambda: (pub_t.publish(thrust), pub_w.publish(winch)))
    assert peer.spin_until(lambda: len(steps) > 100, timeout=40), est.stderr
    peer.spin_for(8.0)

    def cable4_alone() -> bool:
        return len(slack) >= 5 and all(
            [v.value for v in s.values if v.key == 'excluded_cables'] == ['cable4']
            for s in slack[-5:])

    # After the start's transient (other cables slack while the tensions settle; longer on a
    # loaded machine), cable4 alone.
    assert peer.spin_until(cable4_alone, timeout=20), slack[-5:]
    # The status flickered: slack at many steps, and not at most of them.
    assert 20 <= len(slack) <= 0.5 * len(steps), (len(slack), len(steps))
    est.send_signal(signal.SIGINT)
    _, err = est.communicate(timeout=30)
    assert est.returncode == 0, err
    said = [line for line in err.splitlines() if 'slack_cable_excluded' in line]
    # The old log: a warning and an "ok" about every second, 16 lines in 20 s at rest.
    assert 1 <= len(said) <= 3 and said[-1].endswith('slack_cable_excluded (cable4)'), err
    after = err[err.index(said[-1]):]
    assert not any(line.endswith(']: ok') for line in after.splitlines()), err
