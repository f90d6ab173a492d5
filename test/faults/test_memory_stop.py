"""memory_node stopped (SIGSTOP), not killed: its clients time out with a reason, never hang.

Specified outcome: while memory_node is stopped its DDS participant stays in the
graph (within the lease), so ``wait_for_service`` still succeeds and a request is
accepted by DDS but never answered. A client's call (``Spinner.call``, which the
demo, the CLI and the lockstep client use) returns within its timeout with one line
naming the service that did not answer: no hang. After SIGCONT the node answers
again; an update whose call timed out was not acknowledged, and memory_node applies
it at most once (it may have been delivered before the stop ended), so no
acknowledged update is lost and none is applied twice.
"""

from __future__ import annotations

import signal
import time

import pytest
from dexgrip_interfaces.msg import MaterialRecord as MaterialRecordMsg
from dexgrip_interfaces.srv import LookupMaterial, UpdateMaterial

from dexgrip_ros.errors import UserError

MODULE = "dexgrip_ros.memory_node"
TIMEOUT_S = 2.0


def observation(friction: float) -> UpdateMaterial.Request:
    return UpdateMaterial.Request(observed=MaterialRecordMsg(
        material="suede", friction=friction, density_kg_m3=350.0, force_ratio=1.0 / friction))


@pytest.mark.slow
def test_a_stopped_memory_node_times_out_its_clients_with_a_reason_and_resumes(graph, tmp_path):
    proc = graph.start(MODULE, "--ros-args", "-p", f"database:={tmp_path / 'memory.sqlite3'}")
    update = graph.node.create_client(UpdateMaterial, "memory/update_material")
    lookup = graph.node.create_client(LookupMaterial, "memory/lookup_material")
    assert not graph.call(lookup, LookupMaterial.Request(material="suede")).found  # node is up
    assert update.wait_for_service(timeout_sec=15)
    assert graph.call_once(update, observation(0.5)).success          # acknowledged: 1

    proc.proc.send_signal(signal.SIGSTOP)
    try:
        for call, client, request in (
                (graph.call, lookup, LookupMaterial.Request(material="suede")),   # re-sent
                (graph.call_once, update, observation(0.6))):                     # sent once
            t0 = time.monotonic()
            with pytest.raises(UserError) as err:
                call(client, request, timeout=TIMEOUT_S)
            took = time.monotonic() - t0
            assert took < TIMEOUT_S + 1.5, f"{client.srv_name}: returned after {took:.1f} s"
            text = str(err.value)
            assert text == f"service {client.srv_name} did not answer within {TIMEOUT_S:g} s"
        assert proc.proc.poll() is None                     # stopped, not dead
    finally:
        proc.proc.send_signal(signal.SIGCONT)

    found = graph.call(lookup, LookupMaterial.Request(material="suede"), timeout=15.0)
    assert found.found, found.message
    # the acknowledged update is kept; the unacknowledged one applied at most once
    assert 1 <= found.record.lift_count <= 2, found.record
    assert graph.call_once(update, observation(0.7)).success            # serving again
    assert proc.proc.poll() is None, proc.output()
