"""dexgrip replay in-process: the recorded bytes go out only as the type they were."""

from __future__ import annotations

from dexgrip_ros.bags import qos
from dexgrip_ros.bags.writer import BagWriter
from dexgrip_ros.cli import main as dexgrip


def _bag(path, type_hash: str) -> None:
    writer = BagWriter(path)
    topic = writer.add_topic("/chatter", "std_msgs/msg/String", [qos.profile()], type_hash)
    writer.write(topic, b"\x00\x01\x00\x00\x03\x00\x00\x00hi\x00\x00", 1_000)
    writer.close()


def test_replay_refuses_a_type_that_changed(tmp_path, capsys):
    _bag(tmp_path / "old", "RIHS01_" + "00" * 32)
    assert dexgrip(["replay", str(tmp_path / "old")]) == 2
    err = capsys.readouterr().err
    assert "differs from the installed one" in err and len(err.strip().splitlines()) == 1


def test_replay_publishes_the_recorded_messages(tmp_path, capsys):
    _bag(tmp_path / "bag", "")  # no recorded hash: nothing to compare
    assert dexgrip(["replay", str(tmp_path / "bag"), "--json"]) == 0
    assert '"message_count": 1' in capsys.readouterr().out


def test_replay_with_clock_publishes_bag_time(tmp_path, ros):
    import threading

    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import String

    writer = BagWriter(tmp_path / "bag")
    topic = writer.add_topic("/chatter", "std_msgs/msg/String", [qos.profile()])
    for k in range(5):  # 5 messages 0.1 s apart, starting at t = 100 s
        writer.write(topic, b"\x00\x01\x00\x00\x02\x00\x00\x00" + bytes([48 + k]) + b"\x00",
                     100_000_000_000 + k * 100_000_000)
    writer.close()
    peer = ros.add(__import__("rclpy").create_node("peer", context=ros.context))
    clocks, said = [], []
    peer.create_subscription(Clock, "/clock", lambda m: clocks.append(
        m.clock.sec + m.clock.nanosec * 1e-9), 10)
    peer.create_subscription(String, "/chatter", lambda m: said.append(m.data), 10)
    done = []
    thread = threading.Thread(target=lambda: done.append(dexgrip(
        ["replay", str(tmp_path / "bag"), "--clock", "--wait-for-subscribers", "10",
         "--delay", "0.3"])))
    thread.start()
    assert ros.spin_until(lambda: bool(done), timeout=30)
    thread.join()
    ros.spin_until(lambda: len(said) == 5, timeout=2)
    assert done == [0] and said == ["0", "1", "2", "3", "4"]
    assert clocks and 100.0 <= min(clocks) and max(clocks) <= 100.41
    assert clocks == sorted(clocks)
