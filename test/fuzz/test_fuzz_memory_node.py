"""memory_node against hostile requests on every service: alive, nothing invalid stored."""

from __future__ import annotations

from dexgrip_interfaces.msg import LastObject as LastObjectMsg
from dexgrip_interfaces.msg import MaterialRecord as MaterialRecordMsg
from dexgrip_interfaces.srv import GetLastObject, LookupMaterial, SetLastObject, UpdateMaterial
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosfuzz import Fuzzer, rss_mb

from dexgrip_ros.memory_node import MemoryNode

SERVICES = {
    "memory/update_material": (UpdateMaterial, UpdateMaterial.Request(observed=MaterialRecordMsg(
        material="wood", density_kg_m3=700.0, force_ratio=2.0, friction=0.5))),
    "memory/lookup_material": (LookupMaterial, LookupMaterial.Request(material="wood")),
    "memory/set_last_object": (SetLastObject, SetLastObject.Request(last_object=LastObjectMsg(
        visual_id="cup", material="wood", force_ratio_thumb=2.0, force_ratio_finger=2.0,
        weight_n=1.9))),
    "memory/get_last_object": (GetLastObject, GetLastObject.Request()),
}


def test_every_service_survives_hostile_requests(ros, tmp_path, fuzz_n):
    node = ros.add(MemoryNode(context=ros.context, parameter_overrides=[
        Parameter("database", value=str(tmp_path / "m.sqlite3"))]))
    client = ros.add(Node("fuzz_client", context=ros.context))
    fuzzer = Fuzzer(seed=12)
    rss0 = None
    answered = 0
    for name, (srv, template) in SERVICES.items():
        cli = client.create_client(srv, name)
        assert cli.wait_for_service(timeout_sec=5.0)
        for i, req in enumerate(fuzzer.stream(template, fuzz_n)):
            future = cli.call_async(req)
            assert ros.spin_until(future.done, 10.0), f"{name}: request {i} unanswered"
            answered += 1
            if rss0 is None and i == 20:
                rss0 = rss_mb()
    assert answered == len(SERVICES) * fuzz_n
    # everything stored is valid (reading validates every record), and the node
    # still does its job on a fresh material
    node.store.materials()
    node.store.last_object()
    update = client.create_client(UpdateMaterial, "memory/update_material")
    ok = ros.call(update, UpdateMaterial.Request(observed=MaterialRecordMsg(
        material="fuzz-check", density_kg_m3=500.0, force_ratio=3.0, friction=0.4)),
        resend_s=None)
    assert ok.success and ok.record.friction == 0.4 and ok.record.lift_count == 1
    grown = rss_mb() - rss0
    print(f"memory_node fuzz: {fuzz_n} requests per service ({len(SERVICES)} services), "
          f"RSS grew {grown:.2f} MB")   # make fuzz's figures
    assert grown < 20.0, f"RSS grew {grown:.1f} MB"
