"""memory_node under faults: a held write lock, a second server, unservable records."""

import sqlite3

import pytest
from dexgrip_interfaces.msg import MaterialRecord as MaterialRecordMsg
from dexgrip_interfaces.srv import LookupMaterial, UpdateMaterial
from rclpy.node import Node
from rclpy.parameter import Parameter

from dexgrip_ros.errors import UserError
from dexgrip_ros.memory_node import MemoryNode


def memory_node(ros, path):
    return MemoryNode(context=ros.context,
                      parameter_overrides=[Parameter("database", value=str(path))])


def observed(friction=0.5):
    return UpdateMaterial.Request(observed=MaterialRecordMsg(
        material="wood", friction=friction, density_kg_m3=700.0, force_ratio=2.0))


def test_a_held_write_lock_fails_the_request_and_the_node_keeps_serving(ros, tmp_path,
                                                                        monkeypatch):
    monkeypatch.setattr("dexgrip_ros.memory.store.BUSY_TIMEOUT_S", 0.3)
    path = tmp_path / "m.sqlite3"
    ros.add(memory_node(ros, path))
    cn = ros.add(Node("client", context=ros.context))
    update = cn.create_client(UpdateMaterial, "memory/update_material")
    assert ros.call(update, observed(), resend_s=None).success
    other = sqlite3.connect(path, isolation_level=None)
    other.execute("BEGIN IMMEDIATE")
    try:
        res = ros.call(update, observed(0.9), resend_s=None)
        assert not res.success and "locked by another process" in res.message
    finally:
        other.execute("ROLLBACK")
        other.close()
    res = ros.call(update, observed(0.9), resend_s=None)
    assert res.success and res.record.lift_count == 2


def test_a_second_memory_node_on_the_same_file_refuses_to_start(ros, tmp_path):
    path = tmp_path / "m.sqlite3"
    ros.add(memory_node(ros, path))
    with pytest.raises(UserError, match="already served by process"):
        memory_node(ros, path)


def test_a_record_beyond_the_message_ranges_is_refused_not_served(ros, tmp_path):
    """A file written by an older dexgrip with a year-10^292 time: lookup fails cleanly."""
    path = tmp_path / "m.sqlite3"
    ros.add(memory_node(ros, path)).destroy_node()
    ros.nodes.clear()
    db = sqlite3.connect(path)
    db.execute("INSERT INTO materials VALUES ('wood', 700, 2, 0.5, 1, 1e300)")
    db.commit()
    db.close()
    ros.add(memory_node(ros, path))
    cn = ros.add(Node("client", context=ros.context))
    lookup = cn.create_client(LookupMaterial, "memory/lookup_material")
    res = ros.call(lookup, LookupMaterial.Request(material="wood"))
    assert not res.found and "last_update must be at most" in res.message
