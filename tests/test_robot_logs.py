"""Robot logs as records (optcoord.io.robot_logs): ROS 2 bags in both storages and MCAP files,
written here with rosbags' and mcap's own writers from a record made by scipy, read back to
the same record and learned to the same weights as the NPZ of the same data."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from test_off_policy import K0, A, B, record_of

from optcoord.cli import main
from optcoord.errors import SpecError
from optcoord.io.records import write_record

AGENTS = 3
THREE = (
    "[network]\nmatrices = [[[1, 0, 0], [0, 1, 0], [0, 0, 1]]]\nleader = [1.0, 1.0, 1.0]\n\n"
    '[[agents]]\ncount = 3\nstate = ["p", "v"]\ninput = ["u"]\nf = ["v", "p - v"]\n'
    'g = [["0"], ["1"]]\npolicy = ["-3*p - 2*v"]\n\n[cost]\nQ = 1.0\nR = 1.0\n'
)
MAPPING = "\n".join(
    f'[[signal]]\ntopic = "/robot{i}/odom"\nfield = "{field}"\nagent = {i}\nstate = {k}\n'
    for i in range(AGENTS)
    for k, field in enumerate(("pose.pose.position.x", "twist.twist.linear.x"))
) + "\n".join(
    f'[[signal]]\ntopic = "/robot{i}/cmd"\nfield = "data"\nagent = {i}\ninput = 0\n'
    for i in range(AGENTS)
)


@pytest.fixture(scope="module")
def record():
    """Three unstable agents, each under u = -K0 x plus probing, 4 s at 2 ms (scipy)."""
    a = np.kron(np.eye(AGENTS), A)
    blocks = [np.kron(np.eye(AGENTS)[:, [i]], B) for i in range(AGENTS)]
    k0 = [np.kron(np.eye(AGENTS)[[i]], K0) for i in range(AGENTS)]
    x0 = [1.0, -1.0, 0.5, 0.2, -0.3, 0.8]
    return record_of(a, blocks, k0, x0, horizon=4.0, dt=0.002)


def _odometry(store, t, p, v):
    types = store.types
    stamp = types["builtin_interfaces/msg/Time"](sec=int(t), nanosec=round((t % 1) * 1e9))
    header = types["std_msgs/msg/Header"](stamp=stamp, frame_id="map")
    point = types["geometry_msgs/msg/Point"](x=p, y=0.0, z=0.0)
    quat = types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)
    pose = types["geometry_msgs/msg/Pose"](position=point, orientation=quat)
    vec = types["geometry_msgs/msg/Vector3"]
    twist = types["geometry_msgs/msg/Twist"](
        linear=vec(x=v, y=0.0, z=0.0), angular=vec(x=0.0, y=0.0, z=0.0)
    )
    return types["nav_msgs/msg/Odometry"](
        header=header,
        child_frame_id="base_link",
        pose=types["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
        twist=types["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=np.zeros(36)),
    )


def write_bag(path, record, storage):
    """The record's samples as odometry (states) and Float64 commands (inputs) per robot."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    plugin = {"sqlite3": StoragePlugin.SQLITE3, "mcap": StoragePlugin.MCAP}[storage]
    command = store.types["std_msgs/msg/Float64"]
    with Writer(path, version=8, storage_plugin=plugin) as writer:
        odom = [
            writer.add_connection(f"/robot{i}/odom", "nav_msgs/msg/Odometry", typestore=store)
            for i in range(AGENTS)
        ]
        cmd = [
            writer.add_connection(f"/robot{i}/cmd", "std_msgs/msg/Float64", typestore=store)
            for i in range(AGENTS)
        ]
        if record.leader is not None:
            lead = writer.add_connection("/leader/odom", "nav_msgs/msg/Odometry", typestore=store)
        for k, t in enumerate(record.t):
            ns = round(t * 1e9)
            if record.leader is not None:
                msg = _odometry(store, t, record.leader[k, 0], record.leader[k, 1])
                writer.write(lead, ns, store.serialize_cdr(msg, "nav_msgs/msg/Odometry"))
            for i in range(AGENTS):
                msg = _odometry(store, t, record.x[k, i, 0], record.x[k, i, 1])
                writer.write(odom[i], ns, store.serialize_cdr(msg, "nav_msgs/msg/Odometry"))
                data = store.serialize_cdr(command(data=record.u[k, i, 0]), "std_msgs/msg/Float64")
                writer.write(cmd[i], ns, data)


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_a_ros2_bag_is_learned_to_the_weights_of_the_npz_of_the_same_data(
    tmp_path, capsys, record, storage
):
    from optcoord.io.robot_logs import read_robot_log

    bag, mapping = tmp_path / "bag", tmp_path / "mapping.toml"
    write_bag(bag, record, storage)
    mapping.write_text(MAPPING)
    back = read_robot_log(bag, mapping)
    np.testing.assert_allclose(back.t, record.t, rtol=0, atol=1e-9)
    np.testing.assert_allclose(back.x, record.x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(back.u, record.u, rtol=0, atol=1e-9)
    problem = tmp_path / "three.toml"
    problem.write_text(THREE)
    write_record(tmp_path / "rec.npz", record)
    runs = {}
    for name, flags in (
        ("npz", [str(tmp_path / "rec.npz")]),
        ("bag", [str(bag), "--mapping", str(mapping)]),
    ):
        out = tmp_path / f"learned_{name}"
        assert main(["pi", str(problem), "--data", *flags, "--out", str(out)]) == 0
        runs[name] = json.loads((out / "pi.json").read_text())
    for a, b in zip(runs["npz"]["agents"], runs["bag"]["agents"], strict=True):
        np.testing.assert_allclose(b["theta"], a["theta"], rtol=1e-7, atol=1e-9)
    if storage == "mcap":  # the same bag, its agents identified (one model: they are alike)
        out = tmp_path / "identified"
        flags = [str(bag), "--mapping", str(mapping), "--algorithm", "output-error"]
        assert main(["pi", str(problem), "--data", *flags, "--out", str(out)]) == 0
        identified = json.loads((out / "pi.json").read_text())
        for a, b in zip(runs["npz"]["agents"], identified["agents"], strict=True):
            np.testing.assert_allclose(b["theta"], a["theta"], rtol=1e-6)


LEADER_MAPPING = MAPPING + "\n".join(
    f'[[signal]]\ntopic = "/leader/odom"\nfield = "{field}"\nagent = "leader"\nstate = {k}\n'
    for k, field in enumerate(("pose.pose.position.x", "twist.twist.linear.x"))
)


def test_a_bag_with_the_leader_on_its_own_topic_is_learned_as_its_npz(tmp_path):
    """Three oscillators following an oscillating leader (the shipped example), recorded by
    `optcoord record`: the leader's odometry mapped as `agent = "leader"` becomes the record's
    x0, and the bag is learned to the weights of the NPZ."""
    from conftest import cli_learn, cli_record

    from optcoord.io.examples import example_path
    from optcoord.io.records import read_record
    from optcoord.io.robot_logs import read_robot_log

    example = example_path("oscillating_leader.toml")
    npz = tmp_path / "rec.npz"
    assert cli_record(example, npz, "--noise", "0.5", "--horizon", "6", "--dt", "0.005") == 0
    record = read_record(npz)
    bag, mapping = tmp_path / "bag", tmp_path / "mapping.toml"
    write_bag(bag, record, "mcap")
    mapping.write_text(LEADER_MAPPING)
    back = read_robot_log(bag, mapping)
    assert back.leader is not None and record.leader is not None
    np.testing.assert_allclose(back.leader, record.leader, rtol=0, atol=1e-9)
    np.testing.assert_allclose(back.x, record.x, rtol=0, atol=1e-9)
    runs = {}
    for name, data in (("npz", [str(npz)]), ("bag", [str(bag), "--mapping", str(mapping)])):
        out = tmp_path / f"learned_{name}"
        assert cli_learn(example, data[0], out, *data[1:], "--quadrature", "simpson") == 0
        runs[name] = json.loads((out / "pi.json").read_text())
    for a, b in zip(runs["npz"]["agents"], runs["bag"]["agents"], strict=True):
        np.testing.assert_allclose(b["theta"], a["theta"], rtol=1e-7, atol=1e-9)
    mapping.write_text(
        LEADER_MAPPING.replace('agent = "leader"\nstate = 1', 'agent = "leader"\nstate = 2')
    )
    with pytest.raises(SpecError, match="the leader's state 2: the agents have 2"):
        read_robot_log(bag, mapping)
    mapping.write_text(
        LEADER_MAPPING.replace('agent = "leader"\nstate = 1', 'agent = "leader"\ninput = 0')
    )
    with pytest.raises(SpecError, match="the leader has states only"):
        read_robot_log(bag, mapping)


def test_an_mcap_file_with_json_messages_resamples_to_common_times(tmp_path):
    """Two signals logged at different rates and offsets: the common times run from the latest
    first sample to the earliest last one, every dt, each signal interpolated linearly."""
    from mcap.writer import Writer

    from optcoord.io.robot_logs import read_robot_log

    path = tmp_path / "log.mcap"
    with path.open("wb") as f:
        writer = Writer(f)
        writer.start()
        schema = writer.register_schema(name="Sample", encoding="jsonschema", data=b"{}")
        channels = {
            topic: writer.register_channel(topic=topic, message_encoding="json", schema_id=schema)
            for topic in ("/p", "/u")
        }
        for topic, times in (
            ("/p", np.arange(0.0, 2.0, 0.01)),
            ("/u", np.arange(0.005, 2.0, 0.02)),
        ):
            for t in times:
                data = json.dumps({"value": {"x": 3.0 * t + 1.0}}).encode()
                writer.add_message(
                    channels[topic], log_time=round(t * 1e9), data=data, publish_time=round(t * 1e9)
                )
        writer.finish()
    mapping = tmp_path / "map.toml"
    mapping.write_text(
        'dt = 0.05\n[[signal]]\ntopic = "/p"\nfield = "value.x"\nagent = 0\nstate = 0\n'
        '[[signal]]\ntopic = "/u"\nfield = "value.x"\nagent = 0\ninput = 0\n'
    )
    rec = read_robot_log(path, mapping)
    start = 0.005  # the later first sample
    np.testing.assert_allclose(rec.t, np.arange(rec.t.size) * 0.05, atol=1e-12)
    assert rec.t[-1] + start <= 1.985 + 1e-12  # not past the earlier last sample
    np.testing.assert_allclose(rec.x[:, 0, 0], 3.0 * (rec.t + start) + 1.0, atol=1e-9)
    np.testing.assert_allclose(rec.u[:, 0, 0], 3.0 * (rec.t + start) + 1.0, atol=1e-9)


@pytest.mark.parametrize(
    ("edit", "fragment"),
    [
        (
            lambda m: m.replace('field = "data"', 'field = "dta"', 1),
            "/robot0/cmd.dta: not a number",
        ),
        (lambda m: m.replace('topic = "/robot0/cmd"', 'topic = "/nobody"'), "/nobody: no message"),
        (lambda m: m.replace("input = 0", "input = 1", 1), "agent 0's input 0 is not mapped"),
        (lambda m: m.replace("state = 1", "state = 0", 1), "agent 0's state 0 is mapped twice"),
        (lambda m: "stamp = 'when'\n" + m, "stamp: expected"),
    ],
)
def test_a_mapping_that_does_not_fit_the_log_is_named(tmp_path, record, edit, fragment):
    from optcoord.io.robot_logs import read_robot_log

    bag, mapping = tmp_path / "bag", tmp_path / "mapping.toml"
    write_bag(
        bag, record.__class__.from_arrays(record.t[:50], record.x[:50], record.u[:50]), "sqlite3"
    )
    mapping.write_text(edit(MAPPING))
    with pytest.raises(SpecError, match=fragment.replace("[", r"\[")):
        read_robot_log(bag, mapping)


def test_a_robot_log_without_a_mapping_is_exit_2_with_one_line(tmp_path, capsys, record):
    bag = tmp_path / "bag"
    write_bag(
        bag, record.__class__.from_arrays(record.t[:20], record.x[:20], record.u[:20]), "mcap"
    )
    problem = tmp_path / "three.toml"
    problem.write_text(THREE)
    assert main(["pi", str(problem), "--data", str(bag), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert "--mapping" in err and "\n" not in err


def test_a_missing_mcap_file_is_named(tmp_path):
    from optcoord.io.robot_logs import read_robot_log

    mapping = tmp_path / "map.toml"
    mapping.write_text(MAPPING)
    with pytest.raises(SpecError, match=r"absent\.mcap: no such file"):
        read_robot_log(tmp_path / "absent.mcap", mapping)
