"""allocator_node as a real process: commands arrive, stay in limits, and hold when inputs stop."""

from __future__ import annotations

import re
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from std_msgs.msg import Float64

from hct_rov_control.kinematics import pose_to_se3
from hct_rov_control.nodes.common import se3_to_pose_msg
from hct_rov_msgs.msg import AllocationResult, ThrusterCommand, TrajectorySetpoint, WinchCommand

from conftest import REPO


def input_publishers(n):
    """The peer's publishers of the reference and the estimate."""
    return (n.create_publisher(TrajectorySetpoint, '/hct_rov/reference', 10),
            n.create_publisher(Odometry, '/hct_rov/odom', 10))


def home_inputs(lirmm):
    """A reference and an estimate, both at home, in `pool`."""
    ref = TrajectorySetpoint()
    ref.header.frame_id = 'pool'
    se3_to_pose_msg(pose_to_se3(lirmm.home), ref.pose)
    est = Odometry()  # the state estimate: pose and twist (here at rest)
    est.header.frame_id = 'pool'
    se3_to_pose_msg(pose_to_se3(lirmm.home), est.pose.pose)
    return ref, est


def test_allocator_node_commands_then_safe_hold(processes, peer, lirmm):
    # On its timer: the same estimate (one pose), stamped as it is sent.
    node = processes.node('hct_rov_control.nodes.allocator_node', '-r', '__ns:=/hct_rov',
                          '-p', 'input_timeout:=0.3', '-p', 'step_on:=timer')
    n = peer.node
    thrusters, winches, allocations, diagnostics = [], [], [], []
    n.create_subscription(ThrusterCommand, '/hct_rov/thrusters/command', thrusters.append, 50)
    n.create_subscription(WinchCommand, '/hct_rov/winches/command', winches.append, 50)
    n.create_subscription(AllocationResult, '/hct_rov/allocation', allocations.append, 50)
    n.create_subscription(DiagnosticArray, '/diagnostics', diagnostics.append, 50)
    pub_ref = n.create_publisher(TrajectorySetpoint, '/hct_rov/reference', 10)
    pub_pose = n.create_publisher(Odometry, '/hct_rov/odom', 10)
    pub_payload = n.create_publisher(Float64, '/hct_rov/payload', 10)

    ref, est = home_inputs(lirmm)

    def feed():
        ref.header.stamp = est.header.stamp = n.get_clock().now().to_msg()
        pub_ref.publish(ref)
        pub_pose.publish(est)

    timer = n.create_timer(0.02, feed)
    # Before anything arrives it holds; then it allocates.
    assert peer.spin_until(lambda: any(w.mode and w.mode[0] == WinchCommand.MODE_TENSION
                                       for w in winches), timeout=30), node.stderr
    for _ in range(20):
        pub_payload.publish(Float64(data=15.0))
        peer.spin_for(0.05)
    for received in (thrusters, winches, allocations):
        received.clear()
    peer.spin_for(1.0)
    active = [a for a in allocations if a.status != AllocationResult.STATUS_SAFE_HOLD]
    assert len(active) > 20  # 100 Hz for 1 s, with slack for a loaded machine
    last = active[-1]
    assert last.status == AllocationResult.STATUS_OK
    # 15 kg at home: the cables take it, the thrusters stay under 1 N.
    assert max(abs(f) for f in last.thrusts) < 1.0
    assert sum(last.tensions) > 150.0
    for cmd in thrusters:
        f = np.array(cmd.force)
        assert np.all(np.isfinite(f)) and np.all(f >= -70.0 - 1e-9) and np.all(f <= 60.0 + 1e-9)
    for cmd in winches:
        t = np.array(cmd.tension)
        assert np.all(t >= 0.0) and np.all(t <= 1000.0 + 1e-9)
        assert list(cmd.names) == list(lirmm.cables.names)

    # Inputs stop: within the timeout plus a few ticks, thrusters at zero and winches holding.
    n.destroy_timer(timer)
    diagnostics.clear()
    assert peer.spin_until(lambda: winches and winches[-1].mode[0] == WinchCommand.MODE_HOLD,
                           timeout=3.0)
    peer.spin_for(0.2)
    assert all(f == 0.0 for f in thrusters[-1].force)
    assert all(m == WinchCommand.MODE_HOLD for m in winches[-1].mode)
    assert peer.spin_until(lambda: any('stale' in s.message for d in diagnostics
                                       for s in d.status), timeout=3.0)
    assert node.poll() is None  # still running


def test_allocator_node_rejects_bad_parameters_and_keeps_running(processes, peer):
    node = processes.node('hct_rov_control.nodes.allocator_node', '-r', '__ns:=/hct_rov')
    client = peer.node.create_client(SetParameters, '/hct_rov/allocator_node/set_parameters')
    assert peer.spin_until(client.service_is_ready, timeout=30), node.stderr

    def set_param(name, value: ParameterValue):
        # A first request can be lost while the service's reply path is still being matched
        # (service_is_ready only says the request path is): setting a parameter is idempotent,
        # so ask again.
        for _ in range(3):
            future = client.call_async(SetParameters.Request(
                parameters=[ParameterMsg(name=name, value=value)]))
            if peer.spin_until(future.done, timeout=5):
                return future.result().results[0]
            client.remove_pending_request(future)
        raise AssertionError(f'set_parameters {name}: no answer in 3 tries')

    bad = set_param('mode', ParameterValue(type=ParameterType.PARAMETER_STRING,
                                           string_value='submarine'))
    assert not bad.successful
    assert 'mode' in bad.reason and 'submarine' in bad.reason
    bad = set_param('disabled_actuators', ParameterValue(
        type=ParameterType.PARAMETER_STRING_ARRAY, string_array_value=['t9']))
    assert not bad.successful and "t9" in bad.reason
    bad = set_param('allocation.slack_weight', ParameterValue(
        type=ParameterType.PARAMETER_DOUBLE, double_value=-5.0))
    assert not bad.successful and 'allocation.slack_weight' in bad.reason
    read_only = set_param('vehicle.mass', ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                                        double_value=10.0))
    assert not read_only.successful
    good = set_param('mode', ParameterValue(type=ParameterType.PARAMETER_STRING,
                                            string_value='rov'))
    assert good.successful
    good = set_param('disabled_actuators', ParameterValue(
        type=ParameterType.PARAMETER_STRING_ARRAY, string_array_value=['t5']))
    assert good.successful
    assert node.poll() is None


@pytest.mark.parametrize('mass, said', [
    # Outside the declared range: rclpy refuses it, naming the field, the value and the range.
    ('-76.35', 'Parameter vehicle.mass out of range Min: 0.0, Max: 100000.0, value: -76.35'),
    # Inside the range, refused by the model's own rule.
    ('0.0', 'vehicle.mass: must be > 0')])
def test_allocator_node_refuses_a_bad_config(processes, tmp_path, mass, said):
    text = (REPO / 'config' / 'lirmm_pool.yaml').read_text().replace(
        'mass: 76.35', f'mass: {mass}')
    bad = tmp_path / 'bad.yaml'
    bad.write_text(text)
    proc = processes.python('-m', 'hct_rov_control.nodes.allocator_node', '--ros-args',
                            '--params-file', str(bad))
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 2
    assert 'configuration error' in err + out and said in err + out
    assert 'Traceback' not in err


@pytest.mark.parametrize('content, said', [
    ('drop anchors', 'configuration error: cables.anchors: missing from the parameters'),
    ('', 'configuration error: frame_id: missing from the parameters'),
    (b'\xff\xfe/\x00*\x00:\x00', 'configuration error: '),  # UTF-16: refused either way
    ('/**:\n  ros__parameters:\n  bad: [\n', 'configuration error: the ROS arguments were '
     "refused: failed to initialize rcl: Couldn't parse params file"),
])
def test_a_node_refuses_a_params_file_without_the_model_or_one_ros_cannot_parse(
        processes, tmp_path, content, said):
    """No silent defaults: a model key missing from the file (or no model at all: an empty or
    UTF-16 file) is refused by name, as `hct-rov model` does; a file rcl cannot parse is a
    configuration error too. Exit code 2, no traceback."""
    bad = tmp_path / 'bad.yaml'
    if content == 'drop anchors':
        lines = (REPO / 'config' / 'lirmm_pool.yaml').read_text().splitlines()
        start = next(k for k, line in enumerate(lines) if line.strip().startswith('anchors:'))
        end = next(k for k in range(start, len(lines)) if ']' in lines[k])  # a flow list
        bad.write_text('\n'.join(lines[:start] + lines[end + 1:]) + '\n')
    elif isinstance(content, bytes):
        bad.write_bytes(content)
    else:
        bad.write_text(content)
    proc = processes.python('-m', 'hct_rov_control.nodes.allocator_node', '--ros-args',
                            '--params-file', str(bad))
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 2, err
    assert said in err + out, err
    assert 'Traceback' not in err


def test_allocator_node_steps_once_per_new_estimate_as_it_arrives(processes, peer, lirmm):
    """The default step_on "arrival": one allocation per estimate stamp, none for a repeat,
    commands carrying the estimate's stamp as the sample they answer; once the estimates stop
    it steps at `rate` on the last one (4 Hz here: after 0.375 s), and holds after
    input_timeout."""
    node = processes.node('hct_rov_control.nodes.allocator_node', '-r', '__ns:=/hct_rov',
                          '-p', 'input_timeout:=0.3', '-p', 'rate:=4.0')
    n = peer.node
    thrusters, allocations = [], []
    n.create_subscription(ThrusterCommand, '/hct_rov/thrusters/command', thrusters.append, 100)
    n.create_subscription(AllocationResult, '/hct_rov/allocation', allocations.append, 100)
    pub_ref, pub_pose = input_publishers(n)
    ref, est = home_inputs(lirmm)
    stamps = []

    def feed():
        ref.header.stamp = est.header.stamp = n.get_clock().now().to_msg()
        stamps.append(est.header.stamp.sec * 1_000_000_000 + est.header.stamp.nanosec)
        pub_ref.publish(ref)
        pub_pose.publish(est)

    timer = n.create_timer(0.05, feed)
    ok = lambda: [a for a in allocations if a.status == AllocationResult.STATUS_OK]  # noqa: E731
    assert peer.spin_until(lambda: len(ok()) >= 5, timeout=30), node.stderr
    timer.cancel()
    peer.spin_for(0.1)
    for _ in range(3):  # the same estimate again: no new step
        pub_pose.publish(est)
    peer.spin_for(0.15)
    answered = [c.sample_stamp.sec * 1_000_000_000 + c.sample_stamp.nanosec for c in thrusters]
    active = [s for s in answered if s > 0]
    # One command per estimate (20 Hz here, whatever the `rate`), each answering its own.
    assert len(active) == len(set(active)) and set(active) <= set(stamps)
    assert len(active) >= len([s for s in stamps if s >= active[0]]) - 1  # once discovered
    assert peer.spin_until(lambda: allocations[-1].status == AllocationResult.STATUS_SAFE_HOLD,
                           timeout=5)  # starved: the watchdog holds
    assert 'is stale' in allocations[-1].status_text
    assert thrusters[-1].sample_stamp.sec == 0 and thrusters[-1].sample_stamp.nanosec == 0


def allocator_fed_at_home(processes, peer, lirmm, offset):
    """allocator_node (input_timeout 0.3 s) fed a reference and an estimate at home at 50 Hz,
    the estimate stamped offset['s'] [s] back (changed at will), once it allocates: the node,
    its allocations and /diagnostics, and the peer's estimate publisher."""
    node = processes.node('hct_rov_control.nodes.allocator_node', '-r', '__ns:=/hct_rov',
                          '-p', 'input_timeout:=0.3')
    n = peer.node
    allocations, diagnostics = [], []
    n.create_subscription(AllocationResult, '/hct_rov/allocation', allocations.append, 200)
    n.create_subscription(DiagnosticArray, '/diagnostics', diagnostics.append, 200)
    pub_ref, pub_pose = input_publishers(n)
    ref, est = home_inputs(lirmm)

    def feed():
        ref.header.stamp = n.get_clock().now().to_msg()
        est.header.stamp = n.get_clock().now().to_msg()
        est.header.stamp.sec -= offset['s']
        pub_ref.publish(ref)
        pub_pose.publish(est)

    n.create_timer(0.02, feed)
    assert peer.spin_until(lambda: allocations and
                           allocations[-1].status == AllocationResult.STATUS_OK,
                           timeout=30), node.stderr
    return node, allocations, diagnostics, pub_pose


def test_estimates_stamped_in_the_past_hold_safely_then_recover(processes, peer, lirmm):
    """The estimator's stamps jump 10 s back and stay there (its clock restarted, now 10 s off
    the allocator's): the allocator drops them and says so, holds safely when the last good
    one goes stale, takes the new timeline once it has been refused for twice input_timeout,
    and then holds on because every estimate answers a sample 10 s old by its clock. Back in
    sync, it flies again."""
    offset = {'s': 0}
    node, allocations, diagnostics, _ = allocator_fed_at_home(processes, peer, lirmm, offset)
    ok = lambda: allocations and allocations[-1].status == AllocationResult.STATUS_OK  # noqa: E731
    offset['s'] = 10
    seen = len(allocations)
    holds = lambda: [a for a in allocations[seen:]  # noqa: E731
                     if a.status == AllocationResult.STATUS_SAFE_HOLD]
    assert peer.spin_until(holds, timeout=5)
    assert 'estimate is stale' in holds()[0].status_text
    assert any('odom: stamp went back' in s.message for d in diagnostics
               for s in d.status)
    # The new timeline, accepted, answers samples 10 s old: no command goes out.
    said = lambda: [s.message for d in diagnostics for s in d.status]  # noqa: E731
    assert peer.spin_until(lambda: any(re.search(r'commands withheld: estimate answers a '
                                                 r'sample 10\d\d\d ms old', m) for m in said()),
                           timeout=5), said()[-5:]
    offset['s'] = 0
    assert peer.spin_until(ok, timeout=5), allocations[-1].status_text
    assert node.poll() is None


@pytest.mark.parametrize('bad', ['future', 'nan'])
def test_one_estimate_stamped_in_the_future_or_not_finite_is_dropped_and_said(
        processes, peer, lirmm, bad):
    """One `odom` stamped 1000 s ahead (a stranger, a driver's clock gone wrong), or one with a
    NaN position, among genuine ones at 50 Hz: dropped and said on /diagnostics. The future
    stamp is not adopted as the new timeline (it was: the allocator flew on that one pose for
    a second and dropped the genuine estimates), and neither holds a step."""
    node, allocations, diagnostics, pub_pose = allocator_fed_at_home(processes, peer, lirmm,
                                                                     {'s': 0})
    n = peer.node
    odd = Odometry()
    odd.header.frame_id = 'pool'
    se3_to_pose_msg(pose_to_se3(lirmm.home), odd.pose.pose)
    odd.header.stamp = n.get_clock().now().to_msg()
    if bad == 'future':
        odd.header.stamp.sec += 1000
    else:
        odd.pose.pose.position.z = float('nan')
    seen = len(allocations)
    pub_pose.publish(odd)
    peer.spin_for(1.5)
    said = [s.message for d in diagnostics for s in d.status]
    expected = 'ahead of this node\'s clock (beyond 0.1 s); sample dropped' if bad == 'future' \
        else 'odom: sample dropped: not finite'
    assert any(expected in m for m in said), said
    # The future stamp was never the latest: no genuine estimate went back from it.
    assert not any(float(found.group(1)) > time.time() + 100.0 for m in said
                   if (found := re.search(r'stamp went back from ([\d.]+) s', m))), said
    after = allocations[seen:]
    assert len(after) > 50 and all(a.status == AllocationResult.STATUS_OK for a in after), \
        sorted({a.status_text for a in after})
    assert node.poll() is None


def test_with_the_estimates_gone_the_monitor_still_finds_a_broken_cable(processes, peer, lirmm):
    """A cable breaks and the estimator falls silent (it cannot fix the pose any more): the
    allocator, stepping on estimates, keeps stepping at its rate on the last one, so the
    load cell's 0 N is judged within the monitor's time, long before the input_timeout hold
    (1 s here). Before, it waited for the hold: a 250 kg break was found in 0.54 s."""
    from sensor_msgs.msg import JointState

    node = processes.node('hct_rov_control.nodes.allocator_node', '-r', '__ns:=/hct_rov',
                          '-p', 'input_timeout:=1.0')
    n = peer.node
    winches, diagnostics = [], []
    n.create_subscription(WinchCommand, '/hct_rov/winches/command', winches.append, 100)
    n.create_subscription(DiagnosticArray, '/diagnostics', diagnostics.append, 200)
    pub_ref, pub_pose = input_publishers(n)
    pub_cells = n.create_publisher(JointState, '/hct_rov/winches/load_cells', 10)
    ref, est = home_inputs(lirmm)
    ref.payload_kg = 100.0  # the cables carry it: each well above the judged minimum
    state = {'estimates': True, 'broken': False}

    def feed():
        stamp = n.get_clock().now().to_msg()
        ref.header.stamp = est.header.stamp = stamp
        pub_ref.publish(ref)
        if state['estimates']:
            pub_pose.publish(est)
        if winches:  # healthy cells read what was commanded; a broken one reads 0 N
            cells = JointState(name=list(winches[-1].names),
                               effort=[0.0 if state['broken'] and name == 'cable2' else t
                                       for name, t in zip(winches[-1].names,
                                                          winches[-1].tension)])
            cells.header.stamp = stamp
            pub_cells.publish(cells)

    n.create_timer(0.01, feed)
    assert peer.spin_until(lambda: winches and min(winches[-1].tension) > 50.0, timeout=30), \
        node.stderr
    peer.spin_for(1.5)  # past the arming time, healthy
    failed = lambda: [s for d in diagnostics for s in d.status  # noqa: E731
                      if s.message.startswith('cable2 failed')]
    assert not failed()
    state['estimates'], state['broken'] = False, True
    t0 = n.get_clock().now().nanoseconds * 1e-9
    assert peer.spin_until(failed, timeout=5)
    found = n.get_clock().now().nanoseconds * 1e-9 - t0
    assert found < 0.6, found  # detection 0.1 s and a period, not the 1 s hold


def test_the_live_capacity_follows_the_actuators_believed_healthy(processes, peer, lirmm):
    """At home with 15 kg: the capacity of the healthy actuators with the config's disturbance
    box, then, with cable2 disabled at run time, the three-cable figure, with cable2 among the
    lost."""
    from hct_rov_control.capacity import Capacity, FaultCase
    from hct_rov_msgs.msg import Capacity as CapacityMsg

    node = processes.node('hct_rov_control.nodes.allocator_node', '-r', '__ns:=/hct_rov',
                          '-p', 'step_on:=timer', '-p', 'capacity_rate:=20.0')
    n = peer.node
    capacities, diagnostics = [], []
    n.create_subscription(CapacityMsg, '/hct_rov/capacity', capacities.append, 50)
    n.create_subscription(DiagnosticArray, '/diagnostics', diagnostics.append, 50)
    pub_ref, pub_pose = input_publishers(n)
    pub_payload = n.create_publisher(Float64, '/hct_rov/payload', 10)
    ref, est = home_inputs(lirmm)

    def feed():
        ref.header.stamp = est.header.stamp = n.get_clock().now().to_msg()
        pub_ref.publish(ref)
        pub_pose.publish(est)
        pub_payload.publish(Float64(data=15.0))
    n.create_timer(0.02, feed)
    assert peer.spin_until(lambda: any(c.payload_kg == 15.0 for c in capacities), timeout=30), \
        node.stderr
    margin = lirmm.parameters['capacity.margin']
    last = capacities[-1]
    assert last.max_payload_kg == pytest.approx(
        Capacity(lirmm, margin=margin).at_pose(lirmm.home)[0].max_payload_kg, abs=0.1)
    assert 290.0 < last.max_payload_kg < 296.4  # the box costs a little of the 296.4 kg
    assert last.spare_kg == pytest.approx(last.max_payload_kg - 15.0)
    assert last.margin > 0 and list(last.lost) == [] and 'cable1:max' in last.limiting
    assert peer.spin_until(lambda: any(kv.key == 'max_payload_kg' for d in diagnostics
                                       for s in d.status for kv in s.values), timeout=10)
    client = n.create_client(SetParameters, '/hct_rov/allocator_node/set_parameters')
    assert peer.spin_until(client.service_is_ready, timeout=20)
    value = ParameterValue(type=ParameterType.PARAMETER_STRING_ARRAY,
                           string_array_value=['cable2'])
    future = client.call_async(SetParameters.Request(
        parameters=[ParameterMsg(name='disabled_actuators', value=value)]))
    assert peer.spin_until(future.done, timeout=10) and future.result().results[0].successful
    assert peer.spin_until(lambda: 'cable2' in capacities[-1].lost, timeout=10)
    expected = Capacity(lirmm, [FaultCase(('cable2',))], margin).at_pose(lirmm.home)[0] \
        .max_payload_kg
    assert capacities[-1].max_payload_kg == pytest.approx(expected, abs=0.5)
