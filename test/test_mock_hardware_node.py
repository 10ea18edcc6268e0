"""mock_hardware_node as a real process: commands in, sensor topics that move as physics says."""

from __future__ import annotations

import signal

import numpy as np
from nav_msgs.msg import Odometry
from sensor_msgs.msg import FluidPressure, Imu, JointState

from hct_rov_msgs.msg import ThrusterCommand, WinchCommand


def test_mock_hardware_follows_commands_and_holds_without_them(processes, peer, lirmm):
    # The paper's water (no damping, a hull far below the surface): the rise below checks the
    # integrator against F = m a.
    node = processes.node('hct_rov_sim.mock_hardware_node', '-r', '__ns:=/hct_rov',
                          '-p', 'sim.damping_linear:=[0.0, 0.0, 0.0, 0.0, 0.0, 0.0]',
                          '-p', 'sim.damping_quadratic:=[0.0, 0.0, 0.0, 0.0, 0.0, 0.0]',
                          '-p', 'sim.hull_center:=[0.0, 0.0, -10.0]')
    n = peer.node
    got = {'encoders': [], 'load_cells': [], 'imu': [], 'pressure': [], 'truth': []}
    n.create_subscription(JointState, '/hct_rov/winches/encoders', got['encoders'].append, 50)
    n.create_subscription(JointState, '/hct_rov/winches/load_cells', got['load_cells'].append, 50)
    n.create_subscription(Imu, '/hct_rov/imu', got['imu'].append, 50)
    n.create_subscription(FluidPressure, '/hct_rov/pressure', got['pressure'].append, 50)
    n.create_subscription(Odometry, '/hct_rov/ground_truth', got['truth'].append, 50)
    assert peer.spin_until(lambda: all(len(v) > 5 for v in got.values()), timeout=30), node.stderr

    # At rest, holding: the vehicle stays at home on just-taut cables.
    assert got['encoders'][-1].name == list(lirmm.cables.names)
    np.testing.assert_allclose(got['load_cells'][-1].effort, 0.0, atol=8.0)
    # The pressure sensor says where the body origin is (home: at the surface), and its stamp
    # is the sample's.
    z0 = lirmm.water.height(got['pressure'][-1].fluid_pressure)
    assert abs(z0 - lirmm.home[2]) < 0.01
    assert got['pressure'][-1].header.stamp.sec > 0 or got['pressure'][-1].header.stamp.nanosec

    # Slack cables and 20 N up on each vertical thruster: the vehicle rises at 80 N / 76.35 kg.
    pub_t = n.create_publisher(ThrusterCommand, '/hct_rov/thrusters/command', 10)
    pub_w = n.create_publisher(WinchCommand, '/hct_rov/winches/command', 10)
    thrust = ThrusterCommand(names=list(lirmm.thrusters.names), force=[0.0] * 4 + [20.0] * 4)
    slack = WinchCommand(names=list(lirmm.cables.names), mode=[WinchCommand.MODE_SLACK] * 4,
                         length=[3.0] * 4, tension=[0.0] * 4)

    def feed():
        pub_t.publish(thrust)
        pub_w.publish(slack)

    timer = n.create_timer(0.05, feed)
    for v in got.values():
        v.clear()
    peer.spin_for(2.0)
    z = np.array([lirmm.water.height(d.fluid_pressure) for d in got['pressure']])
    vz = np.array([t.twist.twist.linear.z for t in got['truth']])
    stamps = np.array([t.header.stamp.sec + t.header.stamp.nanosec * 1e-9 for t in got['truth']])
    assert z[-1] - z[0] > 0.05
    assert np.all(np.diff(vz[5:]) > -1e-3)  # accelerating upward
    half = len(vz) // 2
    acc = (vz[-1] - vz[half]) / (stamps[-1] - stamps[half])  # by the messages' own clock
    assert 0.7 < acc < 1.3  # 80 N / 76.35 kg = 1.05 m/s^2
    np.testing.assert_allclose(got['load_cells'][-1].effort, 0.0, atol=8.0)  # slack: noise only

    # Commands stop: within the timeout the thrusters go to zero and the speed stops growing.
    n.destroy_timer(timer)
    peer.spin_for(1.5)
    for v in got.values():
        v.clear()
    peer.spin_for(1.0)
    vz = np.array([t.twist.twist.linear.z for t in got['truth']])
    assert abs(vz[-1] - vz[0]) < 0.02
    assert node.poll() is None


def test_mock_hardware_ignores_a_command_with_unknown_names(processes, peer, lirmm):
    # The paper's water (no damping, a hull far below the surface): the rise below checks the
    # integrator against F = m a.
    node = processes.node('hct_rov_sim.mock_hardware_node', '-r', '__ns:=/hct_rov',
                          '-p', 'sim.damping_linear:=[0.0, 0.0, 0.0, 0.0, 0.0, 0.0]',
                          '-p', 'sim.damping_quadratic:=[0.0, 0.0, 0.0, 0.0, 0.0, 0.0]',
                          '-p', 'sim.hull_center:=[0.0, 0.0, -10.0]')
    from diagnostic_msgs.msg import DiagnosticArray

    truth, diags = [], []
    peer.node.create_subscription(Odometry, '/hct_rov/ground_truth', truth.append, 50)
    peer.node.create_subscription(DiagnosticArray, '/diagnostics', diags.append, 100)
    pub = peer.node.create_publisher(ThrusterCommand, '/hct_rov/thrusters/command', 10)
    assert peer.spin_until(lambda: len(truth) > 5, timeout=30), node.stderr
    # Unknown names, and the right names with 7 forces: each ignored, and said.
    for bad in (ThrusterCommand(names=['a'] * 8, force=[60.0] * 8),
                ThrusterCommand(names=list(lirmm.thrusters.names), force=[60.0] * 7)):
        for _ in range(10):
            pub.publish(bad)
            peer.spin_for(0.05)
    assert abs(truth[-1].twist.twist.linear.z) < 1e-3
    said = [s.message for d in diags for s in d.status]
    assert any('thrusters/command ignored: names' in m for m in said), said
    assert any('thrusters/command ignored: 8 names but 7 forces' in m for m in said), said
    assert node.poll() is None


def test_mock_hardware_as_the_clock_steps_in_lockstep_with_the_commands(processes, peer, lirmm):
    """publish_clock: 10 ms steps of simulated time, each only once both commands answered the
    last one (or after lockstep_timeout of wall time without them)."""
    from rosgraph_msgs.msg import Clock

    node = processes.node('hct_rov_sim.mock_hardware_node', '-r', '__ns:=/hct_rov',
                          '-p', 'publish_clock:=true', '-p', 'lockstep_timeout:=0.5')
    n = peer.node
    clock: list[int] = []
    truth: list[Odometry] = []
    n.create_subscription(Odometry, '/hct_rov/ground_truth', truth.append, 100)
    pub_t = n.create_publisher(ThrusterCommand, '/hct_rov/thrusters/command', 100)
    pub_w = n.create_publisher(WinchCommand, '/hct_rov/winches/command', 100)
    answering = {'on': False, 'winches': True}

    def answer(stamp):
        t = ThrusterCommand(names=list(lirmm.thrusters.names), force=[0.0] * 4 + [10.0] * 4)
        t.header.stamp = stamp
        pub_t.publish(t)
        if answering['winches']:
            w = WinchCommand(names=list(lirmm.cables.names), mode=[WinchCommand.MODE_SLACK] * 4,
                             length=[3.0] * 4, tension=[0.0] * 4)
            w.header.stamp = stamp
            pub_w.publish(w)

    def on_clock(msg):
        clock.append(msg.clock.sec * 1_000_000_000 + msg.clock.nanosec)
        if answering['on']:
            answer(msg.clock)

    n.create_subscription(Clock, '/clock', on_clock, 100)
    assert peer.spin_until(lambda: len(clock) >= 2, timeout=30), node.stderr
    # Unanswered: one step per lockstep_timeout of wall time.
    peer.spin_for(2.0)
    idle_steps = len(clock)
    assert 3 <= idle_steps <= 8
    # Answered: as fast as the round trip goes, every step exactly 10 ms.
    answering['on'] = True
    answer(truth[-1].header.stamp)  # the step the clock is waiting in
    peer.spin_for(3.0)
    assert len(clock) - idle_steps > 100
    assert set(np.diff(clock)) == {10_000_000}
    # The stamps of everything the mock publishes are the simulated time (the sensors of a
    # step go out just before its clock tick).
    stamp = truth[-1].header.stamp.sec * 10**9 + truth[-1].header.stamp.nanosec
    assert stamp % 10_000_000 == 0 and clock[-1] - 10_000_000 <= stamp <= clock[-1] + 10_000_000
    # Only one of the two commands answering: back to one step per timeout.
    answering['winches'] = False
    peer.spin_for(0.3)
    before = len(clock)
    peer.spin_for(2.0)
    assert len(clock) - before <= 5
    assert node.poll() is None


def test_the_clock_starts_one_period_in_once_its_listeners_are_there(processes, peer, lirmm):
    """clock_subscribers: no /clock until that many subscriptions (a recorder then holds the
    run from its first step); the first step is one period in, the first a node's timer on
    the ROS clock ticks at, and waits for its first answers beyond lockstep_timeout (a node's
    first step costs more); once answered, one step per lockstep_timeout unanswered. An
    unanswered tick goes out again every CLOCK_REPEAT: rclpy follows /clock best effort."""
    from rosgraph_msgs.msg import Clock

    node = processes.node('hct_rov_sim.mock_hardware_node', '-r', '__ns:=/hct_rov',
                          '-p', 'publish_clock:=true', '-p', 'lockstep_timeout:=1.0',
                          '-p', 'clock_subscribers:=2')
    n = peer.node
    thrusters = n.create_publisher(ThrusterCommand, '/hct_rov/thrusters/command', 10)
    winches = n.create_publisher(WinchCommand, '/hct_rov/winches/command', 10)
    clock: list[int] = []
    n.create_subscription(Clock, '/clock',
                          lambda msg: clock.append(msg.clock.sec * 10**9 + msg.clock.nanosec), 100)
    # Up (in the graph) but one listener short: no clock.
    assert peer.spin_until(lambda: n.count_publishers('/hct_rov/ground_truth') > 0, timeout=60)
    peer.spin_for(2.0)
    assert clock == []
    n.create_subscription(Clock, '/clock', lambda msg: None, 100)
    assert peer.spin_until(lambda: clock, timeout=9.0), node.stderr
    # 10 ms first, and it waits for its answers longer than lockstep_timeout (1 s), sending
    # the tick again every CLOCK_REPEAT (0.5 s) for a node that missed it.
    peer.spin_for(2.5)
    assert 2 <= len(clock) <= 6 and set(clock) == {10_000_000}, clock
    hold = (ThrusterCommand(names=list(lirmm.thrusters.names), force=[0.0] * 8),
            WinchCommand(names=list(lirmm.cables.names), mode=[WinchCommand.MODE_SLACK] * 4,
                         length=[3.0] * 4, tension=[0.0] * 4))
    for pub, msg in zip((thrusters, winches), hold):
        msg.header.stamp.nanosec = 10_000_000
        pub.publish(msg)
    assert peer.spin_until(lambda: 20_000_000 in clock, timeout=5.0)
    peer.spin_for(2.5)
    # Answered: 20 ms at once; then 1 s a step unanswered (each tick sent twice): two or
    # three steps in 2.5 s, fewer under load.
    steps = sorted(set(clock))
    assert clock == sorted(clock) and 2 <= len(steps) <= 5
    assert steps == [(i + 1) * 10_000_000 for i in range(len(steps))]
    assert clock.count(20_000_000) == 2 or len(steps) == 2
    node.send_signal(signal.SIGINT)
    _, err = node.communicate(timeout=30)
    assert node.returncode == 0 and 'starting the clock after' not in err, err[-2000:]


def test_mock_hardware_refuses_a_payload_beyond_reason_and_says_so(processes, peer):
    """1e9 kg on the payload topic turned the simulation to NaN for good while the mock said
    "running"; it is refused by name now, and the world stays finite."""
    from diagnostic_msgs.msg import DiagnosticArray
    from std_msgs.msg import Float64

    node = processes.node('hct_rov_sim.mock_hardware_node', '-r', '__ns:=/hct_rov')
    truth, said = [], []
    peer.node.create_subscription(Odometry, '/hct_rov/ground_truth', truth.append, 50)
    peer.node.create_subscription(DiagnosticArray, '/diagnostics',
                                  lambda m: said.extend(s.message for s in m.status), 50)
    pub = peer.node.create_publisher(Float64, '/hct_rov/payload', 10)
    assert peer.spin_until(lambda: len(truth) > 5 and pub.get_subscription_count(), timeout=30)
    pub.publish(Float64(data=1e9))
    assert peer.spin_until(lambda: any('payload: payload 1e+09 kg refused' in m for m in said),
                           timeout=10), said[-5:]
    peer.spin_for(0.5)
    p = truth[-1].pose.pose.position
    assert np.all(np.isfinite([p.x, p.y, p.z])) and node.poll() is None


def test_telemetry_nobody_hears_flows_once_someone_subscribes(processes, peer, lirmm):
    """The ground truth is sent only to listeners (nodes.common.listened): a subscriber that
    joins a running mock gets it from then on, every tick, with the tick's stamp."""
    node = processes.node('hct_rov_sim.mock_hardware_node', '-r', '__ns:=/hct_rov')
    n = peer.node
    encoders, truth, actuators = [], [], []
    n.create_subscription(JointState, '/hct_rov/winches/encoders', encoders.append, 100)
    assert peer.spin_until(lambda: len(encoders) > 20, timeout=30), node.stderr
    n.create_subscription(Odometry, '/hct_rov/ground_truth', truth.append, 100)
    n.create_subscription(JointState, '/hct_rov/ground_truth/actuators', actuators.append, 100)
    assert peer.spin_until(lambda: len(truth) > 5 and len(actuators) > 5, timeout=10)
    for got in (encoders, truth, actuators):
        got.clear()
    peer.spin_for(1.0)
    stamps = [{(m.header.stamp.sec, m.header.stamp.nanosec) for m in got}
              for got in (encoders, truth, actuators)]
    assert len(stamps[0]) > 50  # 100 Hz
    # The same ticks on the three topics (a message or two in flight at either end).
    assert len(stamps[0] ^ stamps[1]) <= 4 and len(stamps[0] ^ stamps[2]) <= 4
    assert actuators[-1].name == list(lirmm.cables.names + lirmm.thrusters.names)
    assert len(actuators[-1].effort) == lirmm.m + lirmm.p
    assert abs(truth[-1].pose.pose.position.z - lirmm.home[2]) < 0.05  # at home, holding


def test_the_hot_path_message_helpers_give_rclpy_s_own_values():
    """`stamp_ns`, `stamp_msg` and `float64s` are shortcuts for rclpy's conversions: the
    same integers, messages and doubles."""
    import array

    from rclpy.time import Time
    from sensor_msgs.msg import JointState as Joints

    from hct_rov_control.nodes.common import float64s, stamp_msg, stamp_ns

    for ns in (0, 1, 999_999_999, 1_000_000_000, 1_766_345_678_123_456_789):
        assert stamp_msg(ns) == Time(nanoseconds=ns).to_msg()
        assert stamp_ns(stamp_msg(ns)) == Time.from_msg(stamp_msg(ns)).nanoseconds == ns
    try:
        stamp_msg(-1)
    except ValueError as exc:
        assert '-1 ns' in str(exc)
    else:
        raise AssertionError('a negative stamp was accepted')
    values = np.array([0.1, -2.5e300, np.pi, 1e-320])
    msg = Joints(position=float64s(values))
    assert isinstance(msg.position, array.array) and msg.position.typecode == 'd'
    assert np.array_equal(np.array(msg.position), values)
    assert list(Joints(position=float64s([1, 2])).position) == [1.0, 2.0]


def test_the_lockstep_positioning_is_the_truth_with_nobody_on_ground_truth(processes, peer,
                                                                            lirmm):
    """publish_clock with publish_positioning: the perfect fix (odom) goes out at each step
    although nobody subscribes to ground_truth, the telemetry the mock builds only for a
    listener (the fix is made from it)."""
    node = processes.node('hct_rov_sim.mock_hardware_node', '-r', '__ns:=/hct_rov',
                          '-p', 'publish_clock:=true', '-p', 'publish_positioning:=true',
                          '-p', 'lockstep_timeout:=0.2')
    odom: list[Odometry] = []
    peer.node.create_subscription(Odometry, '/hct_rov/odom', odom.append, 100)
    assert peer.spin_until(lambda: len(odom) >= 5, timeout=30), node.stderr
    assert node.poll() is None, node.stderr
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in odom]
    assert all(s % 10_000_000 == 0 for s in stamps) and stamps == sorted(set(stamps))
    assert abs(odom[-1].pose.pose.position.z - lirmm.home[2]) < 0.05
