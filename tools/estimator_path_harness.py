"""The estimator and controller nodes' per-tick decode and estimation, without DDS.

For instruction counts, which a loaded machine does not change (docs/BENCHMARKS.md,
"Where a tick goes"): per tick and digit, the estimator node's decode of its TaxelArray
and AfferentSpikes and ``OnlineEstimators.add_*`` on them, and controller_node's decode
of the same spikes message; ``N`` ticks of random pressed/loaded taxels through the
afferent model, serialised and deserialised as DDS would deliver them. After a warm-up
pass it writes ``/tmp/perf/h_ready_<tag>`` and waits for ``/tmp/perf/h_go_<tag>``, so
callgrind can count the measured pass alone::

    PYTHONPATH=<checkout> valgrind --tool=callgrind --trace-children=yes \
        --instr-atstart=no python tools/estimator_path_harness.py TAG 100 &
    # when /tmp/perf/h_ready_TAG exists:
    callgrind_control -i on PID; touch /tmp/perf/h_go_TAG
    # when /tmp/perf/h_done_TAG exists:
    callgrind_control -i off PID; callgrind_annotate callgrind.out.PID | head

Without valgrind, ``touch /tmp/perf/h_go_TAG`` and it prints the thread CPU time per
digit-tick to ``/tmp/perf/h_done_TAG`` and the outputs' digest to stderr.
"""
import hashlib
import os
import sys
import time

import numpy as np
from dexgrip_interfaces.msg import AfferentSpikes, TaxelArray
from rclpy.serialization import deserialize_message, serialize_message

from dexgrip_ros.afferents.model import AfferentPopulation
from dexgrip_ros.core.constants import DIGITS
from dexgrip_ros.core.sensing import TaxelBlock, UnitTable
from dexgrip_ros.estimation.online import OnlineEstimators
from dexgrip_ros.msgconv import spikes_from_msg, spikes_to_msg, taxels_from_msg, taxels_to_msg


def delivered(msg, msg_type):
    """A message as a subscription receives it (serialised, then deserialised)."""
    return deserialize_message(serialize_message(msg), msg_type)


def main(tag: str, n: int) -> None:
    rng = np.random.default_rng(0)
    pops = {d: AfferentPopulation(19, 19, seed=j) for j, d in enumerate(DIGITS)}
    units = {d: UnitTable.from_units(pops[d].units) for d in DIGITS}
    ticks = []
    for k in range(n):
        row = {}
        for d in DIGITS:
            f = (rng.random((10, 19, 19)) * 0.05 + 0.004).astype(np.float32)
            tb = TaxelBlock(d, k, round(k * 0.01, 6), 1e-3, 1e-3, f, f * 0.1, f * 0.1)
            sp = pops[d].process(f, f * 0.1, f * 0.1, t0=tb.stamp)
            row[d] = (delivered(taxels_to_msg(tb), TaxelArray),
                      delivered(spikes_to_msg(d, units[d], sp), AfferentSpikes))
        ticks.append(row)
    core = OnlineEstimators()

    def run():
        core.reset()
        out = []
        for row in ticks:
            for d in DIGITS:
                out += core.add_taxels(taxels_from_msg(row[d][0]))
            for d in DIGITS:
                digit, table, block = spikes_from_msg(row[d][1])
                out += core.add_spikes(digit, table, block)
                spikes_from_msg(row[d][1])       # controller_node's decode of the same message
        return [(type(e).__name__, e.digit, e.tick, getattr(e, "share", None),
                 getattr(e, "mu", None)) for e in out]

    ref = run()                                  # warm-up: first-call costs stay outside
    open(f"/tmp/perf/h_ready_{tag}", "w").write(str(os.getpid()))
    while not os.path.exists(f"/tmp/perf/h_go_{tag}"):
        time.sleep(0.2)
    t = time.thread_time()
    out = run()
    t = time.thread_time() - t
    open(f"/tmp/perf/h_done_{tag}", "w").write(f"{t / n / 2 * 1e6:.1f} us per digit-tick\n")
    assert out == ref
    print(tag, "digest", hashlib.sha256(repr(out).encode()).hexdigest()[:16], file=sys.stderr)


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]))
