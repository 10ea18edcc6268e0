"""Bags: the launcher's --record writes rosbag2 MCAP that rosbags and the mcap library read back."""

from __future__ import annotations


import yaml
from mcap.reader import make_reader
from rclpy.serialization import deserialize_message
from rosbags.rosbag2 import Reader

from hct_rov_control.recording import typestore
from hct_rov_msgs.msg import AllocationResult

from conftest import hct_rov


def test_launch_record_writes_a_readable_bag(processes, tmp_path):
    bag = tmp_path / 'bag'
    proc = hct_rov('launch', '--record', str(bag), '--duration', '8', env=processes.env)
    assert proc.returncode == 0, proc.stdout[-3000:]
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['storage_identifier'] == 'mcap'
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in meta['topics_with_message_count']}
    for topic in ('/hct_rov/allocation', '/hct_rov/reference', '/hct_rov/estimated_pose',
                  '/hct_rov/winches/encoders', '/hct_rov/ground_truth', '/diagnostics'):
        assert counts.get(topic, 0) > 10, (topic, counts)

    # rosbags: the same topics and counts; custom messages decode with rclpy's CDR.
    with Reader(bag) as reader:
        seen = {c.topic: c.msgcount for c in reader.connections}
        assert seen == {t: n for t, n in counts.items() if n or t in seen}
        alloc = [c for c in reader.connections if c.topic == '/hct_rov/allocation']
        assert alloc[0].msgtype == 'hct_rov_msgs/msg/AllocationResult'
        raws = [raw for _, _, raw in reader.messages(connections=alloc)]
    msgs = [deserialize_message(raw, AllocationResult) for raw in raws]
    assert any(m.status == AllocationResult.STATUS_OK for m in msgs)
    assert all(len(m.tensions) == 4 and len(m.thrusts) == 8 for m in msgs)
    # rosbags' own decoder too, for a message layout that keeps both decoders in agreement.
    decoded = typestore().deserialize_cdr(raws[-1], 'hct_rov_msgs/msg/AllocationResult')
    assert list(decoded.cable_names) == ['cable1', 'cable2', 'cable3', 'cable4']

    # The mcap library, independently: schemas embedded, the same message count.
    with open(next(bag.glob('*.mcap')), 'rb') as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        schemas = {s.name for s in summary.schemas.values()}
        assert 'hct_rov_msgs/msg/AllocationResult' in schemas
        assert sum(summary.statistics.channel_message_counts.values()) == meta['message_count']


def stamps_in_bag(bag, topics) -> dict[str, list[int]]:
    """The header stamps [ns] (/clock: its time) of each of `topics`, in bag order."""
    store = typestore()
    found: dict[str, list[int]] = {t: [] for t in topics}
    with Reader(bag) as reader:
        for c, _, raw in reader.messages([c for c in reader.connections if c.topic in topics]):
            msg = store.deserialize_cdr(raw, c.msgtype)
            stamp = msg.clock if c.topic == '/clock' else msg.header.stamp
            found[c.topic].append(stamp.sec * 10**9 + stamp.nanosec)
    return found


def test_launch_in_simulated_time_answers_its_steps_from_the_start(processes, tmp_path):
    """`hct-rov launch --use-sim-time` (and the launch file's use_sim_time:=true), no mission,
    the nodes' default event-driven steps: the allocator answers the steps, stamped with
    them, and the mock steps without an answer fewer than 10 times in the run (a topic's first
    samples lost to discovery can cost one or two at start). Before, the vehicle resting on
    just-taut cables gave ill-conditioned estimates, and the allocator stamped commands with
    its own /clock, one step behind the estimate when the estimate came first: 10 steps
    unanswered by t = 0.3-0.7 s, and the lockstep crept at 4 steps a second of wall time."""
    bag = tmp_path / 'bag'
    proc = hct_rov('launch', '--use-sim-time', '--record', str(bag), '--duration', '8',
                   env=processes.env)
    assert proc.returncode == 0, proc.stdout[-3000:]
    assert '(10 such steps so far)' not in proc.stdout, proc.stdout[-3000:]
    found = stamps_in_bag(bag, ('/clock', '/hct_rov/thrusters/command'))
    clock = found['/clock']  # an unanswered step's /clock is sent again: repeats
    # The graph's start takes 3.5-4 s of the 8 (the recorder hears the nodes at its own 3 s
    # discovery announcement); 1-4 s of steps follow, fewer on a loaded machine (99 once).
    assert len(clock) > 50 and clock == sorted(clock), clock[:20]
    commanded = set(found['/hct_rov/thrusters/command'])
    # From the recorder's first command on (it subscribes to each topic once it sees it).
    steps = [t for t in sorted(set(clock))[:-1] if t >= min(commanded)]
    answered = sum(t in commanded for t in steps)
    assert answered >= len(steps) - 10, (len(steps), answered)


def test_a_killed_recorder_leaves_a_bag_that_recover_rebuilds(processes, tmp_path):
    """SIGKILL gives the recorder no chance to close its bag: its flushed chunks hold all but
    the last flush_period, and `hct-rov record --recover` makes a complete bag of them."""
    import signal
    import time

    from rosbags.highlevel import AnyReader

    damaged, rebuilt = tmp_path / 'damaged', tmp_path / 'rebuilt'
    processes.node('hct_rov_sim.mock_hardware_node', '-r', '__ns:=/hct_rov')
    rec = processes.python('-m', 'hct_rov_control.nodes.recorder_node', '--ros-args',
                           '-p', f'output:={damaged}', '-p', 'flush_period:=0.5')
    mcap_file = damaged / 'damaged.mcap'
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not (mcap_file.exists() and
                                               mcap_file.stat().st_size > 200_000):
        time.sleep(0.2)
    time.sleep(1.0)
    rec.send_signal(signal.SIGKILL)
    killed_ns = time.time_ns()
    rec.wait()
    assert not (damaged / 'metadata.yaml').exists()  # not closed: a plain reader would fail

    proc = hct_rov('record', '--recover', str(damaged), '--out', str(rebuilt), env=processes.env)
    assert proc.returncode == 0, proc.stderr
    assert 'recovered' in proc.stdout
    with AnyReader([rebuilt], default_typestore=typestore()) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        last = max(t for _, t, _ in reader.messages())
    for topic in ('/hct_rov/winches/encoders', '/hct_rov/ground_truth', '/hct_rov/imu'):
        assert counts.get(topic, 0) > 50, counts
    assert killed_ns - last < 1.5e9  # at most the last flush period (and a margin) is lost
    again = hct_rov('record', '--recover', str(damaged), '--out', str(rebuilt), env=processes.env)
    assert again.returncode == 2 and 'will not overwrite a bag' in again.stderr


def test_a_stalled_recorder_loses_nothing_the_nodes_publish(processes, peer, tmp_path):
    """A recorder starved for 1.5 s (SIGSTOP) while 750 samples go out at 500 Hz: its
    shared-memory queue overflows, and DDS resends what it missed from the publisher's
    history (the nodes' in simulated time, `output_qos(True)`: the last PUBLISH_HISTORY =
    1000) into the recorder's (RECORD_QOS, every sample kept). The bag holds every sample, in
    order. With the wall clock's history of 10 it lost about 500, and with a recorder keeping
    the last 100 about 1300; a stall longer than the history loses the samples that fell out
    of it before the resend."""
    import signal
    import time

    from rclpy.duration import Duration
    from rosbags.highlevel import AnyReader
    from sensor_msgs.msg import JointState

    from hct_rov_control.nodes.common import PUBLISH_HISTORY, output_qos

    assert PUBLISH_HISTORY > 750

    bag = tmp_path / 'bag'
    rec = processes.python('-m', 'hct_rov_control.nodes.recorder_node', '--ros-args',
                           '-p', f'output:={bag}', '-p', 'topics:=["/stall"]',
                           '-p', 'known_topics:=["/stall=sensor_msgs/msg/JointState"]')
    pub = peer.node.create_publisher(JointState, '/stall', output_qos(simulated_time=True))
    assert peer.spin_until(lambda: pub.get_subscription_count() > 0, timeout=60)
    time.sleep(0.5)
    sent = 0

    def publish_for(seconds: float, rate: float = 500.0) -> None:
        nonlocal sent
        due = time.monotonic()
        for _ in range(int(seconds * rate)):
            pub.publish(JointState(position=[float(sent)]))
            sent += 1
            due += 1.0 / rate
            time.sleep(max(0.0, due - time.monotonic()))

    publish_for(0.5)
    rec.send_signal(signal.SIGSTOP)
    try:
        publish_for(1.5)
    finally:
        rec.send_signal(signal.SIGCONT)
    publish_for(0.5)
    # The recorder has every sample once the publisher's history is acknowledged (DDS resends
    # on its heartbeat, every few seconds).
    assert pub.wait_for_all_acked(Duration(seconds=30))
    # ... and has written them once its bag stops growing (it goes to disk every flush_period,
    # 0.5 s): the executor takes the samples after the middleware has acknowledged them.
    mcap_file = bag / 'bag.mcap'
    size, still_since, deadline = -1, time.monotonic(), time.monotonic() + 30
    while time.monotonic() < deadline and time.monotonic() - still_since < 1.5:
        now_size = mcap_file.stat().st_size if mcap_file.exists() else -1
        if now_size != size:
            size, still_since = now_size, time.monotonic()
        time.sleep(0.1)
    rec.send_signal(signal.SIGINT)
    _, err = rec.communicate(timeout=30)
    assert rec.returncode == 0, err[-2000:]
    with AnyReader([bag], default_typestore=typestore()) as reader:
        recorded = [reader.deserialize(raw, c.msgtype).position[0]
                    for c, _, raw in reader.messages()]
    assert sent == 1250
    assert recorded == [float(k) for k in range(sent)]


def test_a_lockstep_recorder_records_the_clock_once_it_hears_the_graph(processes, peer,
                                                                       tmp_path):
    """ready_nodes: the recorder subscribes to /clock, which a lockstep mock's first step
    waits for (clock_subscribers), only once it hears every node named and has matched every
    publisher it sees of what it records. A recorder that had not discovered trajectory_node
    while the others had missed the first 3.3 s of `reference` (seen in CI), and the bag
    no longer replayed to its commands. A name that is not fully qualified is refused."""
    import signal

    import rclpy
    from std_msgs.msg import Float64

    from hct_rov_control.nodes.common import output_qos

    bad = processes.python('-m', 'hct_rov_control.nodes.recorder_node', '--ros-args',
                           '-p', f'output:={tmp_path / "bad"}', '-p', 'ready_nodes:=["late_node"]')
    _, err = bad.communicate(timeout=60)
    assert bad.returncode == 2 and 'ready_nodes' in err and 'late_node' in err, err[-2000:]

    rec = processes.python('-m', 'hct_rov_control.nodes.recorder_node', '--ros-args',
                           '-p', f'output:={tmp_path / "bag"}', '-p', 'topics:=["/clock"]',
                           '-p', 'ready_nodes:=["/hct_rov/late_node"]')
    n = peer.node
    assert peer.spin_until(lambda: 'recorder_node' in n.get_node_names(), timeout=60)
    peer.spin_for(1.5)
    assert n.count_subscribers('/clock') == 0  # the node it waits for is not there
    late = rclpy.create_node('late_node', namespace='/hct_rov', context=peer.context)
    try:
        late.create_publisher(Float64, '/hct_rov/late', output_qos(simulated_time=True))
        assert peer.spin_until(lambda: n.count_subscribers('/clock') == 1, timeout=15)
    finally:
        late.destroy_node()
    rec.send_signal(signal.SIGINT)
    _, err = rec.communicate(timeout=30)
    assert rec.returncode == 0, err[-2000:]
    assert 'heard the 1 ready_nodes after' in err and 'without hearing' not in err, err[-2000:]


def test_a_start_gate_waits_for_its_hold_or_gives_up_at_its_limit():
    """StartGate (the mock's first step, a lockstep recorder's /clock): nothing missing for
    `hold` on end opens it; anything missing starts the hold again; past `limit` it gives up."""
    from hct_rov_control.nodes.common import StartGate

    gate = StartGate(hold=0.2, limit=1.0, since=10.0)
    assert gate.poll(['a node'], 10.1) is None
    assert gate.poll([], 10.2) is None and gate.poll([], 10.35) is None
    assert gate.poll(['a publisher of /x'], 10.39) is None  # heard, then lost: again
    assert gate.poll([], 10.5) is None and gate.poll([], 10.69) is None
    assert gate.poll([], 10.71) is True
    late = StartGate(hold=0.2, limit=1.0, since=10.0)
    assert late.poll(['a node'], 11.0) is None and late.poll(['a node'], 11.01) is False
