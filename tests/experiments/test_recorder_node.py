"""recorder_node through ROS: no loss at 1 kHz, SIGKILL-safe bags, metadata, types, exit codes."""

from __future__ import annotations

import re
import signal
import sys
import time

import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosbags.rosbag2 import Reader

from conftest import executable, wait_for
from ros_helpers import diagnostic_values
from uam_experiments.bags import bag_summary, message_counts, read_bag, read_messages

pytestmark = [pytest.mark.ros, pytest.mark.timeout(90)]

RECORDER = executable("uam_experiments", "recorder_node")

#: Publishes N JointStates on /joint_states at RATE Hz from its own process (the
#: stack's QoS: reliable, depth 100), message k with position[0] = k; prints progress.
PUBLISHER = r"""
import sys, time
import rclpy
from rclpy.duration import Duration
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
n, rate = int(sys.argv[1]), float(sys.argv[2])
rclpy.init()
node = rclpy.create_node('joint_state_publisher_1khz')
pub = node.create_publisher(JointState, '/joint_states',
                            QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
deadline = time.monotonic() + 30
while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
    time.sleep(0.01)
time.sleep(0.5)  # let discovery settle on the recorder's side too
print('matched', pub.get_subscription_count(), flush=True)
msg = JointState(name=['q1', 'q2'], position=[0.0, 0.0], velocity=[0.0, 0.0], effort=[0.0, 0.0])
t0 = time.monotonic()
for k in range(n):
    delay = t0 + k / rate - time.monotonic()
    if delay > 0:
        time.sleep(delay)
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(k * 1_000_000, 1_000_000_000)
    msg.position[0] = float(k)
    pub.publish(msg)
    if (k + 1) % 50 == 0:
        print('sent', k + 1, flush=True)
print('published', n, 'in', round(time.monotonic() - t0, 3), 's', flush=True)
print('acked', pub.wait_for_all_acked(Duration(seconds=10)), flush=True)
node.destroy_node()
rclpy.shutdown()
"""


def start_recorder(processes, *params, expect_up=True):
    args = [RECORDER, "--ros-args"]
    for p in params:
        args += ["-p", p]
    proc = processes.start(args, name="recorder_node")
    if expect_up:
        assert wait_for(lambda: "is up" in processes.output(proc) or proc.poll() is not None,
                        30), processes.output(proc)
        assert proc.poll() is None, processes.output(proc)
    return proc


def start_publisher(processes, n, rate=1000.0):
    return processes.start([sys.executable, "-c", PUBLISHER, str(n), str(rate)],
                           name="publisher")


def sent_so_far(processes, proc) -> int:
    counts = re.findall(r"^sent (\d+)$", processes.output(proc), re.M)
    return int(counts[-1]) if counts else 0


def stop_within_2s(processes, proc):
    start = time.monotonic()
    code = processes.stop(proc, signal.SIGINT, timeout=2.0)
    elapsed = time.monotonic() - start
    assert code == 0, f"exit code {code} after {elapsed:.2f} s:\n{processes.output(proc)}"
    return elapsed


def test_recorder_loses_no_message_at_1khz_and_exits_0_within_2s_of_sigint(
        processes, tmp_path):
    bag = tmp_path / "bag"
    recorder = start_recorder(processes, f"output_dir:={bag}")
    n = 3500  # 3.5 s at 1 kHz
    publisher = start_publisher(processes, n)
    assert wait_for(lambda: publisher.poll() is not None, 45), processes.output(publisher)
    out = processes.output(publisher)
    assert publisher.returncode == 0 and "acked True" in out, out
    elapsed = stop_within_2s(processes, recorder)
    states = read_bag(bag, ["/joint_states"])["/joint_states"]
    indices = [int(msg.position[0]) for _, msg in states]
    print(f"published {n}, recorded {len(states)}, SIGINT to exit {elapsed:.2f} s; "
          f"{processes.output(publisher).splitlines()[-2]}")
    assert len(states) == n
    assert indices == list(range(n))
    times = [t for t, _ in states]
    assert times == sorted(times)
    assert "0 dropped, 0 lost" in processes.output(recorder)


def test_sigkilled_recorder_leaves_a_bag_readable_up_to_its_last_flush(processes, tmp_path):
    bag = tmp_path / "bag"
    recorder = start_recorder(processes, f"output_dir:={bag}", "flush_period:=0.5")
    publisher = start_publisher(processes, 6000)
    assert wait_for(lambda: sent_so_far(processes, publisher) >= 2500
                    or publisher.poll() is not None, 45), processes.output(publisher)
    before = sent_so_far(processes, publisher)
    recorder.send_signal(signal.SIGKILL)
    recorder.wait(timeout=5)
    after = sent_so_far(processes, publisher)  # published by the time it was dead
    summary = bag_summary(bag)
    messages = read_messages(bag)  # every message deserializes, or this raises
    states = [m for m in messages if m.topic == "/joint_states"]
    indices = [int(m.msg.position[0]) for m in states]
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    on_disk = {e["topic_metadata"]["name"]: e["message_count"]
               for e in meta["topics_with_message_count"]}
    print(f"killed after {before}-{after} messages published; the bag holds {len(states)} "
          f"(metadata.yaml of the last flush says {on_disk['/joint_states']}), "
          f"complete={summary.complete}, read by {summary.reader}")
    assert not summary.complete and summary.reader == "mcap-scan"
    assert indices == list(range(len(states)))  # a gap-free prefix
    # About one flush period (0.5 s = 500 messages) plus what was in flight is lost;
    # the bound leaves room for a loaded machine.
    assert before - 1000 <= len(states) <= after
    assert 0 < on_disk["/joint_states"] <= len(states)
    assert all(m.msg is not None for m in messages)


def test_clean_stop_writes_valid_metadata_and_custom_types_round_trip_with_latched_ones(
        processes, ros_node, tmp_path):
    from test_bag_io import same, sample_messages

    node, spin_until = ros_node
    msgs = sample_messages()
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    volatile = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    pubs = {}
    for topic, msg in msgs.items():
        if topic == "/diagnostics":
            continue  # the recorder's own diagnostics are recorded too
        qos = latched if topic in ("/controller/command", "/planned_trajectory") else volatile
        pubs[topic] = node.create_publisher(type(msg), topic, qos)
    # Latched messages published before the recorder exists must still be recorded.
    pubs["/controller/command"].publish(msgs["/controller/command"])
    pubs["/planned_trajectory"].publish(msgs["/planned_trajectory"])
    diags = []
    node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, volatile)

    bag = tmp_path / "bag"
    recorder = start_recorder(processes, f"output_dir:={bag}", "diagnostics_period:=0.25")
    assert spin_until(lambda: all(p.get_subscription_count() >= 1 for p in pubs.values()), 20)
    spin_until(lambda: False, 0.3)
    for topic, pub in pubs.items():
        if topic not in ("/controller/command", "/planned_trajectory"):
            pub.publish(msgs[topic])

    def mine():
        return [diagnostic_values(d) for d in diags
                if d.status and d.status[0].name == "uam_experiments: recorder_node"]

    def all_written():
        return mine() and all(int(mine()[-1][f"written {t}"]) >= 1 for t in pubs)

    assert spin_until(all_written, 15), mine()[-1:]
    values = mine()[-1]
    assert values["bag_path"] == str(bag) and values["dropped"] == "0"
    assert values["lost"] == "0" and int(values["queue_depth"]) >= 0
    assert int(values["file_bytes"]) > 0
    stop_within_2s(processes, recorder)

    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["storage_identifier"] == "mcap" and info["version"] == 9
    counts = message_counts(bag)
    topics = {e["topic_metadata"]["name"]: e for e in info["topics_with_message_count"]}
    assert {t: e["message_count"] for t, e in topics.items()} == counts
    assert info["message_count"] == sum(counts.values())
    for topic, msg in msgs.items():
        meta = topics[topic]["topic_metadata"]
        assert meta["serialization_format"] == "cdr" and meta["offered_qos_profiles"]
        assert meta["type"] == type(msg).__module__.split(".")[0] + "/msg/" + type(msg).__name__
    assert meta["offered_qos_profiles"][0]["reliability"] == "reliable"
    assert topics["/controller/command"]["topic_metadata"]["offered_qos_profiles"][0][
        "durability"] == "transient_local"
    with Reader(bag) as reader:
        assert {c.topic: c.msgcount for c in reader.connections} == counts
        assert sum(1 for _ in reader.messages()) == sum(counts.values())
    back = read_bag(bag, deserialize="rclpy")
    for topic in pubs:
        assert len(back[topic]) == 1, (topic, len(back[topic]))
        assert same(back[topic][0][1], msgs[topic]), topic
    assert len(back["/diagnostics"]) >= 1
    rosbags = read_bag(bag)
    assert rosbags["/controller/status"][0][1].law == "iterative_steering"
    assert rosbags["/supervisor/state"][0][1].failed_joints == ["q2"]


@pytest.mark.parametrize("intake", ["poll", "executor"])
def test_use_sim_time_stamps_messages_with_the_sim_time_they_arrive_at(
        processes, ros_node, tmp_path, intake):
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    node, spin_until = ros_node
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    clock_pub = node.create_publisher(Clock, "/clock", qos)
    state_pub = node.create_publisher(JointState, "/joint_states", qos)
    bag = tmp_path / "bag"
    recorder = start_recorder(processes, f"output_dir:={bag}", "use_sim_time:=true",
                              "topics:=[/joint_states]", f"intake:={intake}")
    # The recorder's time source, and with intake=poll its own /clock subscription
    # (for the stamps: /clock itself is not recorded here).
    assert spin_until(lambda: clock_pub.get_subscription_count() >= (2 if intake == "poll" else 1)
                      and state_pub.get_subscription_count() >= 1, 20)
    spin_until(lambda: False, 0.3)
    for k in range(20):
        clock = Clock()
        clock.clock.sec, clock.clock.nanosec = 1000 + k, 0
        clock_pub.publish(clock)
        spin_until(lambda: False, 0.05)  # the time source takes it before the state comes
        state_pub.publish(JointState(name=["q1"], position=[float(k)]))
        spin_until(lambda: False, 0.05)
    spin_until(lambda: False, 0.3)
    stop_within_2s(processes, recorder)
    assert set(read_bag(bag)) == {"/joint_states"}
    states = read_bag(bag)["/joint_states"]
    assert len(states) == 20
    stamps = [t for t, _ in states]  # ns
    # Each state is stamped with a sim time of this run (not the wall clock), most
    # with the clock published just before it.
    assert all(1000 * 10**9 <= t <= 1019 * 10**9 for t in stamps), stamps
    exact = sum(t == (1000 + int(msg.position[0])) * 10**9 for t, msg in states)
    assert exact >= 15, stamps


def test_publisher_with_incompatible_qos_is_reported_by_node_name(processes, ros_node, tmp_path):
    from sensor_msgs.msg import JointState

    node, spin_until = ros_node
    best_effort = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
    volatile = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    node.create_publisher(JointState, "/joint_states", best_effort)
    from uam_msgs.msg import ControllerCommand
    node.create_publisher(ControllerCommand, "/controller/command", volatile)
    diags = []
    node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, volatile)
    recorder = start_recorder(processes, f"output_dir:={tmp_path / 'bag'}",
                              "diagnostics_period:=0.2")

    def reported():
        out = processes.output(recorder)
        return ("/joint_states: the publisher of node" in out and "best effort" in out
                and "/controller/command: the publisher of node" in out and "volatile" in out)

    assert spin_until(reported, 15), processes.output(recorder)
    assert node.get_name() in processes.output(recorder)
    assert spin_until(lambda: any(diagnostic_values(d).get("incompatible_publishers") == "2"
                                  for d in diags), 5)
    stop_within_2s(processes, recorder)


@pytest.mark.parametrize("params,name,text", [
    (["topics:=[/joint_states, /no_such_topic]"], "topics", "/no_such_topic"),
    (["topics:=[/clock, /clock]"], "topics", "twice"),
    (["stamp_source:=gps"], "stamp_source", "must be one of"),
    ([], "output_dir", "not empty"),
], ids=["unknown topic", "duplicate topic", "bad stamp source", "non-empty output_dir"])
def test_bad_parameter_makes_the_node_exit_1_with_a_message_naming_it(
        processes, tmp_path, params, name, text):
    existing = tmp_path / "old_bag"
    existing.mkdir()
    (existing / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
    output = existing if name == "output_dir" else tmp_path / "new_bag"
    proc = start_recorder(processes, f"output_dir:={output}", *params, expect_up=False)
    assert wait_for(lambda: proc.poll() is not None, 30), processes.output(proc)
    out = processes.output(proc)
    assert proc.returncode == 1, out
    assert f"parameter '{name}'" in out and text in out, out
    assert (existing / "metadata.yaml").read_text() == "rosbag2_bagfile_information: {}\n"
    assert not (tmp_path / "new_bag").exists()
