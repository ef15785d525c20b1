"""uam_experiments.bags without ROS processes: writing, SIGKILL-truncated reading, metadata,
extraction."""

from __future__ import annotations

import json
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from rosbags.rosbag2 import Reader, ReaderError

from uam_experiments.bags import (BagError, BagWriter, joint_state_arrays, make_typestore,
                                  message_counts, offered_qos, read_bag, read_messages,
                                  scan_mcap)
from uam_experiments.recorder_parameters import (RECORDER_PARAMETERS, TOPICS, resolve_output_dir,
                                                 select_topics)
from uam_common.parameters import ParameterError, validate_parameters

pytestmark = pytest.mark.timeout(60)

rclpy_serialization = pytest.importorskip("rclpy.serialization")
serialize_message = rclpy_serialization.serialize_message


def sample_messages():
    """One non-trivial rclpy message of every type the recorder knows, by topic."""
    from builtin_interfaces.msg import Duration, Time
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    from uam_msgs.msg import ActuatorFault, ControllerCommand, ControllerStatus, SupervisorState

    stamp = Time(sec=12, nanosec=345_000_000)
    nan = float("nan")
    state = JointState(name=["x", "y", "q3", "q4"], position=[1.0, -2.0, 0.5, 0.25],
                       velocity=[0.1, 0.2, 0.3, 0.4], effort=[3.0, -4.0, 0.0, 0.0])
    state.header.stamp = stamp
    command = JointState(name=["x"], effort=[2.5])
    command.header.stamp = stamp
    status = ControllerStatus(
        law=ControllerStatus.LAW_ITERATIVE_STEERING, phase="contraction", iteration=3,
        command_sequence=7, joint_names=["q1", "q2"], reference_position=[1.0, nan],
        reference_velocity=[0.0, nan], feedback_position=[0.9, 0.1],
        feedback_velocity=[0.01, -0.02], error_position=[0.1, nan], error_velocity=[-0.01, nan],
        output_effort=[4.0, 0.0], actuated_joint_names=["q1"], output_acceleration=[0.5],
        saturated=True, goal_reached=False, compute_time=1.5e-4, compute_time_max=9e-4,
        ticks=2**40 + 5, missed_deadlines=2, note="clipped")
    status.header.stamp = stamp
    controller_command = ControllerCommand(
        sequence=4, law=ControllerStatus.LAW_DFL_TRACKING, joint_names=["x", "y", "q3", "q4"],
        goal_position=[1.0, 2.0, 0.0, 0.0], duration=5.0,
        compensator_start=[0.0, 0.0, 0.0, 0.0], compensator_end=[1.0, 0.0, 0.0, 0.0],
        passive_joints=["q3", "q4"])
    supervisor = SupervisorState(
        phase=SupervisorState.PHASE_FAULT, active_law="computed_torque", goal_kind="regulate",
        iteration=1, joint_names=["q1", "q2"], goal_position=[1.0, 0.5],
        position_error=[0.2, -0.1], velocity_error=[0.0, 0.0], error_norm=0.2236,
        passive_joints=["q2"], failed_joints=["q2"], residuals=[0.01, 3.2],
        residual_thresholds=[0.5, 0.5], joint_states_ok=True, controller_ok=False,
        message="fault on q2")
    fault = ActuatorFault(joint_name="q2", kind=ActuatorFault.KIND_PARTIAL, onset_time=1.25,
                          detection_time=1.3, residual=3.2, threshold=0.5,
                          delivered_fraction=0.4, new_law="computed_torque",
                          message="partial loss")
    fault.header.stamp = stamp
    trajectory = JointTrajectory(joint_names=["x", "y"], points=[
        JointTrajectoryPoint(positions=[0.0, 0.0], velocities=[0.0, 0.0],
                             time_from_start=Duration(sec=0)),
        JointTrajectoryPoint(positions=[1.0, 2.0], accelerations=[0.1, 0.2],
                             time_from_start=Duration(sec=5, nanosec=5))])
    diagnostics = DiagnosticArray(status=[DiagnosticStatus(
        level=DiagnosticStatus.WARN, name="uam_sim: sim_node", message="running",
        hardware_id="pr", values=[KeyValue(key="rate", value="1000")])])
    return {"/joint_states": state, "/effort_command": command,
            "/clock": Clock(clock=stamp), "/controller/status": status,
            "/controller/command": controller_command, "/supervisor/state": supervisor,
            "/faults": fault, "/planned_trajectory": trajectory, "/diagnostics": diagnostics}


def new_bag(path, topics=TOPICS):
    bag = BagWriter(path, make_typestore())
    index = {t.name: bag.add_topic(t.name, t.type, [offered_qos(t.depth, t.transient_local)])
             for t in topics}
    bag.open()
    return bag, index


def same(a, b) -> bool:
    """rclpy message equality with NaN == NaN."""
    if type(a) is not type(b):
        return False
    if hasattr(a, "get_fields_and_field_types"):
        return all(same(getattr(a, f), getattr(b, f)) for f in a.get_fields_and_field_types())
    if isinstance(a, float):
        return a == b or (np.isnan(a) and np.isnan(b))
    if isinstance(a, (list, tuple)) or hasattr(a, "tolist"):
        a, b = list(a), list(b)
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    return a == b


def test_every_recorded_type_including_custom_uam_msgs_round_trips_through_a_bag(tmp_path):
    msgs = sample_messages()
    bag, index = new_bag(tmp_path / "bag")
    for k, (topic, msg) in enumerate(msgs.items()):
        bag.write(index[topic], 1_000 + k, serialize_message(msg))
    bag.close()

    back = read_messages(tmp_path / "bag", deserialize="rclpy")
    assert [m.topic for m in back] == list(msgs)
    for m in back:
        assert same(m.msg, msgs[m.topic]), m.topic
    # rosbags objects, built from the definitions stored in the bag: same content.
    rb = {m.topic: m.msg for m in read_messages(tmp_path / "bag")}
    status, sent = rb["/controller/status"], msgs["/controller/status"]
    assert status.law == "iterative_steering" and status.ticks == 2**40 + 5
    assert status.note == "clipped" and status.saturated is True
    np.testing.assert_array_equal(status.reference_position, sent.reference_position)
    assert rb["/controller/command"].passive_joints == ["q3", "q4"]
    assert rb["/supervisor/state"].failed_joints == ["q2"]
    assert rb["/faults"].kind == 2 and rb["/faults"].delivered_fraction == 0.4
    assert rb["/planned_trajectory"].points[1].time_from_start.nanosec == 5
    assert rb["/diagnostics"].status[0].values[0].value == "1000"
    assert rb["/clock"].clock.sec == 12


def test_type_hashes_in_the_bag_are_those_of_the_installed_interfaces(tmp_path):
    from ament_index_python.packages import get_package_share_directory
    bag, _ = new_bag(tmp_path / "bag")
    bag.close()
    meta = yaml.safe_load((tmp_path / "bag" / "metadata.yaml").read_text())
    for entry in meta["rosbag2_bagfile_information"]["topics_with_message_count"]:
        package, _, name = entry["topic_metadata"]["type"].split("/")
        description = Path(get_package_share_directory(package)) / "msg" / f"{name}.json"
        expected = json.loads(description.read_text())["type_hashes"][0]["hash_string"]
        assert entry["topic_metadata"]["type_description_hash"] == expected


def test_closed_bag_has_valid_rosbag2_metadata_that_rosbags_reader_opens(tmp_path):
    msgs = sample_messages()
    bag, index = new_bag(tmp_path / "bag")
    for k in range(250):
        bag.write(index["/joint_states"], 10_000 + k, serialize_message(msgs["/joint_states"]))
        if k % 100 == 0:
            bag.write(index["/faults"], 10_000 + k, serialize_message(msgs["/faults"]))
            bag.flush()
    bag.close()
    info = yaml.safe_load((tmp_path / "bag" / "metadata.yaml").read_text())
    info = info["rosbag2_bagfile_information"]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    assert info["relative_file_paths"] == ["bag.mcap"]
    assert info["message_count"] == 253
    by_topic = {e["topic_metadata"]["name"]: e for e in info["topics_with_message_count"]}
    assert set(by_topic) == {t.name for t in TOPICS}
    for t in TOPICS:
        meta = by_topic[t.name]["topic_metadata"]
        assert meta["type"] == t.type and meta["serialization_format"] == "cdr"
        (qos,) = meta["offered_qos_profiles"]
        assert qos["reliability"] == "reliable" and qos["depth"] == t.depth
        assert qos["durability"] == ("transient_local" if t.transient_local else "volatile")
    counts = message_counts(tmp_path / "bag")
    assert {k: by_topic[k]["message_count"] for k in by_topic} == counts
    assert counts["/joint_states"] == 250 and counts["/faults"] == 3
    with Reader(tmp_path / "bag") as reader:
        assert reader.message_count == 253
        assert {c.topic: c.msgcount for c in reader.connections} == counts
        assert sum(1 for _ in reader.messages()) == 253


def test_rosbags_refuses_a_killed_writers_file_which_scan_reads(tmp_path):
    bag, index = new_bag(tmp_path / "bag", select_topics(["/joint_states"]))
    data = serialize_message(sample_messages()["/joint_states"])
    for k in range(30):
        bag.write(index["/joint_states"], k, data)
    bag.flush()
    shutil.copytree(tmp_path / "bag", tmp_path / "killed")  # what a SIGKILL leaves
    bag.close()
    with pytest.raises(ReaderError):
        with Reader(tmp_path / "killed") as reader:
            list(reader.messages())
    scan = scan_mcap(tmp_path / "killed" / "bag.mcap")
    assert not scan.complete and len(scan.messages) == 30
    assert scan_mcap(tmp_path / "bag" / "bag.mcap").complete
    # The metadata.yaml left behind is the one of the last flush.
    meta = yaml.safe_load((tmp_path / "killed" / "metadata.yaml").read_text())
    assert meta["rosbag2_bagfile_information"]["message_count"] == 30
    assert message_counts(tmp_path / "killed")["/joint_states"] == 30


def test_bag_cut_at_any_byte_reads_back_exactly_the_messages_of_its_complete_chunks(tmp_path):
    msgs = sample_messages()
    bag, index = new_bag(tmp_path / "bag")
    definitions_end = bag.bytes_on_disk
    per_chunk, sent = [], 0
    for chunk in range(12):
        per_chunk.append(20 + 7 * chunk)
        for k in range(per_chunk[-1]):
            topic = "/joint_states" if k % 5 else "/controller/status"
            bag.write(index[topic], 1_000_000 * sent, serialize_message(msgs[topic]))
            sent += 1
        bag.flush()
    bag.abort()  # no footer: as if killed after the last flush
    full = (tmp_path / "bag" / "bag.mcap").read_bytes()
    # Where each chunk record ends (a walk over the top-level records: opcode, u64 length).
    chunk_ends, pos = [], 8
    while pos < len(full):
        length = int.from_bytes(full[pos + 1: pos + 9], "little")
        if full[pos] == 0x06:
            chunk_ends.append(pos + 9 + length)
        pos += 9 + length
    assert len(chunk_ends) == 12
    rng = np.random.default_rng(1)
    cuts = {0, 1, 7, 8, 9, 20, definitions_end - 1, definitions_end, len(full)}
    for end in chunk_ends:
        cuts.update({end - 1, end, end + 1})
    cuts.update(int(c) for c in rng.integers(0, len(full), 60))
    cut_dir = tmp_path / "cut"
    for cut in sorted(c for c in cuts if 0 <= c <= len(full)):
        if cut_dir.exists():
            shutil.rmtree(cut_dir)
        cut_dir.mkdir()
        shutil.copy(tmp_path / "bag" / "metadata.yaml", cut_dir)
        (cut_dir / "bag.mcap").write_bytes(full[:cut])
        expected = sum(n for n, end in zip(per_chunk, chunk_ends) if end <= cut)
        back = read_messages(cut_dir)
        assert len(back) == expected, (cut, len(back), expected)
        assert all(m.msg is not None for m in back)
        assert [m.timestamp for m in back] == [1_000_000 * i for i in range(expected)]
        if cut >= definitions_end:  # metadata.yaml names every topic from the start
            assert set(read_bag(cut_dir, deserialize=None)) == {t.name for t in TOPICS}


#: Writes JointStates (message k with position[0] = k) into the bag argv[1] until
#: killed, flushing every 40 messages and printing how many are on disk then.
KILLED_WRITER = r"""
import sys
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from uam_experiments.bags import BagWriter, make_typestore, offered_qos
bag = BagWriter(sys.argv[1], make_typestore(), chunk_size=4096)
index = bag.add_topic("/joint_states", "sensor_msgs/msg/JointState", [offered_qos(100)])
bag.open()
msg = JointState(name=["q1", "q2"], position=[0.0, 0.0], velocity=[0.0, 0.0])
k = 0
while True:
    msg.position[0] = float(k)
    bag.write(index, 1_000_000 * k, serialize_message(msg))
    k += 1
    if k % 40 == 0:
        bag.flush()
        print("flushed", k, flush=True)
"""


def test_writer_killed_mid_write_leaves_every_flushed_message_readable(tmp_path):
    bag = tmp_path / "bag"
    writer = subprocess.Popen([sys.executable, "-c", KILLED_WRITER, str(bag)],
                              stdout=subprocess.PIPE, text=True)
    try:
        flushed, deadline = 0, time.monotonic() + 30
        while flushed < 2000 and time.monotonic() < deadline:
            line = writer.stdout.readline()
            if not line:
                break
            flushed = int(line.split()[1])
        writer.send_signal(signal.SIGKILL)  # mid-write: between two flushes
    finally:
        writer.kill()
        writer.wait(timeout=10)
        writer.stdout.close()
    assert flushed >= 2000, f"the writer flushed {flushed} messages only"
    with pytest.raises(ReaderError):
        with Reader(bag) as reader:
            list(reader.messages())
    states = read_bag(bag)["/joint_states"]
    # Every flushed message, and those of the 4 KiB chunks ended since: a gap-free
    # prefix in write order, each deserialized whole.
    assert len(states) >= flushed
    assert [int(msg.position[0]) for _, msg in states] == list(range(len(states)))
    assert [t for t, _ in states] == [1_000_000 * k for k in range(len(states))]


def test_chunks_end_at_chunk_size_without_a_flush(tmp_path):
    bag = BagWriter(tmp_path / "bag", make_typestore(), chunk_size=2048)
    index = bag.add_topic("/joint_states", "sensor_msgs/msg/JointState", [offered_qos(100)])
    bag.open()
    data = serialize_message(sample_messages()["/joint_states"])
    for k in range(200):
        bag.write(index, k, data)
    bag.abort()  # never flushed
    scan = scan_mcap(tmp_path / "bag" / "bag.mcap")
    # Everything up to the last full chunk is on disk (2 KiB hold about 12 messages).
    assert 200 - 2048 // len(data) - 1 <= len(scan.messages) < 200


def test_messages_written_out_of_time_order_read_back_in_time_order(tmp_path):
    bag, index = new_bag(tmp_path / "bag", select_topics(["/joint_states", "/clock"]))
    data = serialize_message(sample_messages()["/joint_states"])
    clock = serialize_message(sample_messages()["/clock"])
    stamps = [50, 40, 45, 10, 30, 20, 60, 5]
    for k, stamp in enumerate(stamps):
        bag.write(index["/joint_states" if k % 2 else "/clock"], stamp, data if k % 2 else clock)
        if k % 3 == 2:
            bag.flush()
    bag.close()
    with Reader(tmp_path / "bag") as reader:
        assert [t for _, t, _ in reader.messages()] == sorted(stamps)
    assert [m.timestamp for m in read_messages(tmp_path / "bag")] == sorted(stamps)
    info = yaml.safe_load((tmp_path / "bag" / "metadata.yaml").read_text())
    info = info["rosbag2_bagfile_information"]
    assert info["starting_time"]["nanoseconds_since_epoch"] == 5
    assert info["duration"]["nanoseconds"] == 55


def test_bag_killed_right_after_opening_lists_its_topics_and_no_message(tmp_path):
    bag, _ = new_bag(tmp_path / "bag")
    shutil.copytree(tmp_path / "bag", tmp_path / "killed")
    bag.close()
    counts = message_counts(tmp_path / "killed")
    assert counts == {t.name: 0 for t in TOPICS}
    assert read_bag(tmp_path / "killed") == {t.name: [] for t in TOPICS}


def test_joint_state_arrays_put_each_joint_in_its_column_and_nan_where_absent(tmp_path):
    from sensor_msgs.msg import JointState
    bag, index = new_bag(tmp_path / "bag", select_topics(["/joint_states", "/effort_command"]))
    for k in range(5):
        state = JointState(name=["q1", "q2"], position=[k, -k], velocity=[0.5 * k, 0.0],
                           effort=[2.0 * k, 0.0])
        state.header.stamp.sec, state.header.stamp.nanosec = 3, k * 1_000_000
        bag.write(index["/joint_states"], 10**9 + k * 10**6, serialize_message(state))
        command = JointState(name=["q2"] if k == 4 else ["q1"], effort=[7.0])
        bag.write(index["/effort_command"], 10**9 + k * 10**6, serialize_message(command))
    bag.close()
    states = joint_state_arrays(tmp_path / "bag")
    assert states.names == ("q1", "q2") and len(states) == 5
    np.testing.assert_allclose(states.receive_times, 1.0 + 1e-3 * np.arange(5))
    np.testing.assert_allclose(states.stamps, 3.0 + 1e-3 * np.arange(5))
    np.testing.assert_array_equal(states.positions, np.c_[np.arange(5), -np.arange(5)])
    np.testing.assert_array_equal(states.efforts[:, 0], 2.0 * np.arange(5))
    commands = joint_state_arrays(read_bag(tmp_path / "bag")["/effort_command"])
    assert commands.names == ("q1", "q2")
    assert np.isnan(commands.positions).all()
    np.testing.assert_array_equal(commands.efforts[:4, 0], 7.0)
    assert np.isnan(commands.efforts[:4, 1]).all() and commands.efforts[4, 1] == 7.0
    # rclpy messages work as well as rosbags ones.
    rclpy_commands = joint_state_arrays(
        read_bag(tmp_path / "bag", ["/effort_command"], deserialize="rclpy")["/effort_command"])
    np.testing.assert_array_equal(rclpy_commands.efforts, commands.efforts)


def test_reading_a_directory_that_is_no_bag_fails_with_a_clear_error(tmp_path):
    with pytest.raises(BagError, match="no such bag"):
        read_messages(tmp_path / "missing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(BagError, match="no MCAP file"):
        read_messages(tmp_path / "empty")


def test_output_dir_refuses_a_non_empty_directory_and_accepts_an_empty_one(tmp_path):
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "metadata.yaml").write_text("x")
    with pytest.raises(ParameterError) as error:
        resolve_output_dir(str(tmp_path / "full"))
    assert error.value.name == "output_dir" and "not empty" in str(error.value)
    (tmp_path / "afile").write_text("x")
    with pytest.raises(ParameterError, match="output_dir"):
        resolve_output_dir(str(tmp_path / "afile"))
    (tmp_path / "empty").mkdir()
    assert resolve_output_dir(str(tmp_path / "empty")) == tmp_path / "empty"
    assert resolve_output_dir("", now=0).name.startswith("bag_19")
    bag, _ = new_bag(tmp_path / "empty", select_topics(["/clock"]))
    bag.close()
    with pytest.raises(BagError, match="exists"):
        new_bag(tmp_path / "empty")


def test_topics_parameter_refuses_unknown_and_duplicate_names_naming_it():
    for bad in (["/joint_states", "/nope"], ["/clock", "/clock"], []):
        with pytest.raises(ParameterError) as error:
            select_topics(validate_parameters(RECORDER_PARAMETERS, {"topics": bad})["topics"])
        assert error.value.name == "topics"
    assert [t.name for t in select_topics(["/faults", "/clock"])] == ["/faults", "/clock"]
