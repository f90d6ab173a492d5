"""afferent_node: taxel force streams in, spike trains of four afferent classes out.

Per digit it subscribes to ``tactile/<digit>/taxels`` (TaxelArray) and
publishes ``tactile/<digit>/spikes`` (AfferentSpikes, sparse events, one
message per input message covering the same samples). The population of a
digit (FA-I, SA-I, SA-II, FA-II units; ``dexgrip_ros.afferents``) is built
from the first message's grid, pitch and sample period, and keeps its filter
and integrator state across messages. A latched ``sim/scene_reset`` resets
every population, so a new scene starts from rest.

A bad message (inconsistent lengths, NaN/inf, negative normal force, time
going backwards, a changed grid) is dropped with one warning line; the state
stays as it was before that message, and the node keeps running.

Parameters (validated on start and on every change):
  ``seed`` (int): noise seed; each digit gets its own stream from it.
  ``<CLASS>.gain``, ``<CLASS>.threshold``, ``<CLASS>.refractory_s`` for
  CLASS in FA_I, SA_I, FA_II, SA_II: model parameters (defaults in
  docs/AFFERENTS.md). Changing one rebuilds the populations at the next reset.
  ``fault.silence``, ``fault.noise_scale``, ``fault.sensor_noise_n``,
  ``fault.spike_latency_ticks``: fault injection (``dexgrip_ros/faults.py``: silenced
  classes, scaled noise, a late spike stream), from the next reset.
"""

from __future__ import annotations

import time

import numpy as np
from dexgrip_interfaces.msg import AfferentSpikes, TaxelArray
from rclpy.node import Node
from std_msgs.msg import Header

from dexgrip_ros import topics
from dexgrip_ros.afferents.model import AfferentPopulation
from dexgrip_ros.afferents.params import CLASS_NAMES, AfferentParams
from dexgrip_ros.core.sensing import TaxelBlock, UnitTable, repair_dead_taxels
from dexgrip_ros.errors import UserError
from dexgrip_ros.faults import MAX_LATENCY_TICKS, MAX_NOISE_SCALE, SpikeChannel, parse_silence
from dexgrip_ros.msgconv import (
    MessageCache,
    seconds,
    spikes_to_msg,
    taxel_array_from_cdr,
    taxels_from_msg,
)
from dexgrip_ros.nodeutil import (
    EndpointReporter,
    ParameterValidator,
    float_param,
    int_param,
    plain_param,
    run_node,
)
from dexgrip_ros.sim.skin import SENSOR_NOISE_N
from dexgrip_ros.tracing import Tracer

_CLASS_FIELDS = ("gain", "threshold", "refractory_s")
# The populations keep their state (filters, integrators) within a scene; a new
# parameter set would tear it mid-stream, so changes apply when the scene resets.
NEXT_RESET = "applies from the next sim/scene_reset (populations are rebuilt then)"


class AfferentNode(Node):
    """Encodes each digit's taxel stream as afferent spike trains."""

    NAME = "afferent_node"

    def __init__(self, **kwargs) -> None:
        # kwargs go to rclpy's Node (context, parameter_overrides, namespace, ...).
        #: publication stamps for `dexgrip bench loop` (off unless DEXGRIP_TRACE_DIR is set)
        self.tracer = Tracer(self.NAME)
        super().__init__(self.NAME, **kwargs)
        defaults = AfferentParams()
        self.declare_parameter("seed", 0, int_param(
            f"noise seed (digit i draws from seed*2+i); {NEXT_RESET}", 0, 2**31 - 1))
        for code, name in CLASS_NAMES.items():
            cp = defaults.by_code(code)
            self.declare_parameter(f"{name}.gain", cp.gain, float_param(
                f"{name} gain; {NEXT_RESET}", unit="imp/s per intensity unit"))
            self.declare_parameter(f"{name}.threshold", cp.threshold,
                                   float_param(f"{name} intensity threshold; {NEXT_RESET}"))
            self.declare_parameter(f"{name}.refractory_s", cp.refractory_s, float_param(
                f"{name} absolute refractory period (0 = off, as the original model); "
                f"{NEXT_RESET}", 0.0, 0.1, unit="s"))
        self.declare_parameter("fault.silence", "", plain_param(
            "fault injection: comma-separated afferent classes that fire no spike (e.g. "
            f"FA_I; dexgrip_ros/faults.py); {NEXT_RESET}"))
        self.declare_parameter("fault.noise_scale", 1.0, float_param(
            "fault injection: the noise the afferents encode is this many times the taxel "
            "sensor's (seeded white noise of sd fault.sensor_noise_n x sqrt(scale^2 - 1) added "
            f"to every force sample before encoding); {NEXT_RESET}", 1.0, MAX_NOISE_SCALE))
        self.declare_parameter("fault.sensor_noise_n", SENSOR_NOISE_N, float_param(
            f"the taxel sensor's noise that fault.noise_scale scales; {NEXT_RESET}", 0.0, 0.01,
            unit="N"))
        self.declare_parameter("fault.spike_latency_ticks", 0, int_param(
            "fault injection: the spike stream is this many messages late (each digit's "
            "message k carries the spikes of message k - n, restamped; none in the first n); "
            f"{NEXT_RESET}", 0, MAX_LATENCY_TICKS))
        checks = {f"{n}.{f}": self._check_class_value(n, f)
                  for n in CLASS_NAMES.values() for f in _CLASS_FIELDS}
        checks["fault.silence"] = self._check_silence
        ParameterValidator(self, checks)
        self.params: AfferentParams = self._params_from_node()
        self.add_post_set_parameters_callback(lambda _: self._reload_params())
        self.populations: dict[str, AfferentPopulation] = {}
        self._channels: dict[str, SpikeChannel] = {}
        self._units: dict[str, UnitTable] = {}
        self._warm_up()
        self.publishers_: dict[str, object] = {}
        for i, digit in enumerate(topics.DIGITS):
            self.publishers_[digit] = self.create_publisher(
                AfferentSpikes, topics.spikes(digit), topics.STREAM_QOS)
            # raw: read in place from the CDR bytes (msgconv.taxel_array_from_cdr)
            self.create_subscription(
                TaxelArray, topics.taxels(digit),
                lambda raw, d=digit, k=i: self._on_taxel_bytes(d, k, raw), topics.STREAM_QOS,
                raw=True)
        self.create_subscription(Header, topics.SCENE_RESET, self._on_reset, topics.LATCHED_QOS)
        self.rejected = 0
        #: Taxel messages that never arrived, per digit: a jump in the simulator's tick
        #: counter (a reliable queue that overflowed under load drops the oldest
        #: samples silently; here they are counted and reported).
        self.lost: dict[str, int] = dict.fromkeys(topics.DIGITS, 0)
        self._last_tick: dict[str, int] = {}
        self._msgs = MessageCache()     # each digit's AfferentSpikes, refilled per message
        EndpointReporter(self)

    def _warm_up(self) -> None:
        """Compile (or load from numba's cache) the model's kernels before subscribing.

        Otherwise the first taxel message would wait for the JIT (about 10 s on a
        fresh install) while the simulator's stream piles up.
        """
        start = time.monotonic()
        pop = AfferentPopulation(2, 2, params=self.params)
        frame = np.zeros((2, 2, 2), np.float32)
        pop.process(frame, frame, frame)
        self.get_logger().info(f"afferent model ready in {time.monotonic() - start:.1f} s")

    # -- parameters ------------------------------------------------------------
    def _check_class_value(self, cls_name: str, field: str):
        def check(value) -> str | None:
            try:
                AfferentParams().with_class(cls_name, **{field: float(value)})
            except (UserError, TypeError, ValueError) as exc:
                return str(exc)
            return None
        return check

    @staticmethod
    def _check_silence(value) -> str | None:
        try:
            parse_silence(value)
        except UserError as exc:
            return str(exc)
        return None

    def _channel(self, index: int) -> SpikeChannel:
        """A digit's fault channel for a new population (the fault.* parameters now)."""
        gp = self.get_parameter
        return SpikeChannel(parse_silence(gp("fault.silence").value),
                            float(gp("fault.noise_scale").value),
                            float(gp("fault.sensor_noise_n").value),
                            int(gp("fault.spike_latency_ticks").value),
                            int(gp("seed").value), index)

    def _params_from_node(self) -> AfferentParams:
        params = AfferentParams()
        for name in CLASS_NAMES.values():
            params = params.with_class(name, **{
                f: float(self.get_parameter(f"{name}.{f}").value) for f in _CLASS_FIELDS})
        return params

    def _reload_params(self) -> None:
        self.params = self._params_from_node()
        self.get_logger().info("afferent parameters changed: populations rebuild on next reset")

    # -- streams -----------------------------------------------------------------
    def _population(self, index: int, taxels: TaxelBlock) -> tuple[AfferentPopulation, bool]:
        """The digit's population and whether it is new (kept only once a block passed)."""
        digit = taxels.digit
        pop = self.populations.get(digit)
        if pop is None:
            seed = int(self.get_parameter("seed").value) * 2 + index
            return AfferentPopulation(taxels.rows, taxels.cols, pitch_m=float(taxels.pitch_m),
                                      dt=float(taxels.sample_period_s), params=self.params,
                                      seed=seed), True
        if not (abs(pop.dt - taxels.sample_period_s) <= 1e-12
                  and abs(pop.pitch_m - taxels.pitch_m) <= 1e-12):   # NaN fails too
            raise UserError(f"sample period or pitch changed mid-stream "
                            f"({taxels.sample_period_s:g} s, {taxels.pitch_m:g} m)")
        return pop, False

    def _on_taxel_bytes(self, digit: str, index: int, raw: bytes) -> None:
        try:
            msg = taxel_array_from_cdr(raw)
        except UserError as exc:
            self.rejected += 1
            self.get_logger().warning(f"{digit}: taxel message dropped: {exc}",
                                      throttle_duration_sec=1.0)
            return
        self._on_taxels(digit, index, msg)

    def _on_taxels(self, digit: str, index: int, msg: TaxelArray) -> None:
        try:
            if msg.digit != digit:
                raise UserError(f"message for digit '{msg.digit}' on the {digit} topic")
            taxels = repair_dead_taxels(taxels_from_msg(msg))
            pop, new = self._population(index, taxels)
            channel = self._channel(index) if new else self._channels[digit]
            block = channel.encode(pop, taxels.normal_n, taxels.shear_x_n, taxels.shear_y_n,
                                   t0=taxels.stamp)
        except UserError as exc:
            self.rejected += 1
            self._last_tick[digit] = int(msg.tick)   # it came: dropped, not lost
            self.get_logger().warning(f"{digit}: taxel message dropped: {exc}",
                                      throttle_duration_sec=1.0)
            return
        if new:   # a population is defined by a message whose block passed, not by any first one
            self.populations[digit] = pop
            self._channels[digit] = channel
            self._units[digit] = UnitTable.from_units(pop.units)  # constant per population
            self.get_logger().info(
                f"{digit}: {pop.n_units} afferent units on a {taxels.rows}x{taxels.cols} grid, "
                f"dt {taxels.sample_period_s * 1e3:g} ms")
        self._count_lost(digit, taxels.tick)
        self.publishers_[digit].publish(spikes_to_msg(digit, self._units[digit], block,
                                                      self._msgs.get(digit, AfferentSpikes)))
        self.tracer.stamp(f"spikes/{digit}", taxels.tick)

    def _count_lost(self, digit: str, tick: int) -> None:
        last = self._last_tick.get(digit)
        self._last_tick[digit] = tick
        if last is not None and tick > last + 1:
            missing = tick - last - 1
            self.lost[digit] += missing
            self.get_logger().warning(
                f"{digit}: {missing} taxel message(s) lost before tick {tick} "
                f"({self.lost[digit]} since the scene reset; a queue overflowed?)",
                throttle_duration_sec=1.0)

    def _on_reset(self, msg: Header) -> None:
        # Rebuilt from the next message, with the current parameters.
        self.populations.clear()
        self._last_tick.clear()
        self.lost = dict.fromkeys(topics.DIGITS, 0)
        self.get_logger().info(f"scene reset at t = {seconds(msg.stamp):.3f} s")

    def destroy_node(self) -> None:
        """Write the tick trace (when tracing), then go."""
        self.tracer.flush()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run dexgrip_ros afferent_node``."""
    return run_node(AfferentNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
