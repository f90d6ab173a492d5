"""Run-time estimators for the node and the controller (numpy only, no torch per tick).

- :class:`FrictionEstimator`: mu from the FA-I spikes of a press (§5.2 inputs),
  once per grasp.
- :class:`SlipEstimator`: the slipping share of a digit's contact from the spikes
  of the last ``window_s`` (§5.3 inputs), updated with every
  :class:`~dexgrip_ros.afferents.model.SpikeBlock` the digit's population emits.

Both load a model file (:func:`~dexgrip_ros.estimation.modelfile.read_weights`,
tensors only, no torch), refuse one made for another task, and map spikes to inputs
through :func:`~dexgrip_ros.estimation.datasets.unit_channels` and the same
feature code as the datasets, so the node's estimate for a trial's spikes is the
model's output on that trial's dataset pattern (tested). A node is a thin
adapter: build the estimator from the unit table it receives, feed it blocks,
publish what it returns.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from dexgrip_ros.errors import UserError
from dexgrip_ros.estimation import datasets
from dexgrip_ros.estimation.modelfile import ModelFileError, Weights, layer_tensors, read_weights
from dexgrip_ros.estimation.pipeline import model_paths


class _NumpyMLP:
    """The forward pass of an MLP in float64 numpy (a few µs for one pattern)."""

    def __init__(self, model) -> None:
        # model: a file's Weights (modelfile.read_weights, no torch) or the torch MLP
        if isinstance(model, Weights):
            t = {k: np.array(v, dtype=np.float64) for k, v in model.tensors.items()}
        else:
            t = {k: v.detach().double().numpy().copy() for k, v in model.tensors().items()}
        self.inv_std = 1.0 / t["x_std"]
        self.mean = t["x_mean"]
        *hidden, (w_out, b_out) = layer_tensors(t)
        #: the hidden layers' (weight, bias), input side first; then the output's
        self.layers = hidden
        self.w_out, self.b_out = w_out[0], float(b_out[0])
        self.logistic = model.output == "logistic"

    def __call__(self, x: np.ndarray) -> float:
        h = (x - self.mean) * self.inv_std
        for w, b in self.layers:
            h = np.tanh(w @ h + b)
        z = float(self.w_out @ h) + self.b_out
        return 1.0 / (1.0 + np.exp(-z)) if self.logistic else z


def _load(path: str | Path, task: str) -> tuple[Any, dict[str, Any]]:
    model, meta = read_weights(path)
    if meta.get("task") != task:
        raise ModelFileError(f"model file {path}: a {meta.get('task')} model, not {task}")
    feats = meta.get("features")
    if not isinstance(feats, dict) or feats.get("task") != task:
        raise ModelFileError(f"model file {path}: no {task} feature parameters")
    return model, meta


def _check_units(units: np.ndarray, pitch_m: float, params: dict[str, Any], n: int
                 ) -> np.ndarray:
    try:
        ch = datasets.unit_channels(units, pitch_m, params)
    except (KeyError, ValueError, TypeError) as exc:
        raise UserError(f"unexpected unit table ({exc})") from None
    if int(ch.max(initial=-1)) + 1 > n or not (ch >= 0).any():
        raise UserError("unexpected unit table: it does not give the model's input channels")
    return ch


class FrictionEstimator:
    """The mu of a press from its FA-I spikes (the thesis's §5.2 network)."""

    def __init__(self, model, meta: dict[str, Any], units: np.ndarray, pitch_m: float) -> None:
        self.params = meta["features"]
        self.meta = meta
        self.cols = int(units["col"].max()) + 1
        self.channels = _check_units(units, pitch_m, self.params, self.cols)
        self.n_units = int(units.size)
        self._net = _NumpyMLP(model)
        self.n_inputs = int(meta["n_inputs"])

    @classmethod
    def from_file(cls, path: str | Path | None, units: np.ndarray, pitch_m: float = 1e-3,
                  protocol: str = "thesis") -> FrictionEstimator:
        """Load ``path`` (default: the committed ``models/friction-<protocol>.pt``)."""
        path = path or model_paths("friction", protocol)["trial"]
        model, meta = _load(path, "friction")
        return cls(model, meta, units, pitch_m)

    def inputs(self, spikes: np.ndarray) -> np.ndarray:
        """Network input of dense spikes [increments, units] of the press."""
        spikes = np.asarray(spikes)
        if spikes.ndim != 2 or spikes.shape[1] != self.n_units:
            raise UserError(f"press spikes: expected [increments, {self.n_units}] units, "
                            f"got shape {spikes.shape}")
        p = self.params
        if spikes.shape[0] != p["increments"]:
            raise UserError(f"press spikes: expected {p['increments']} increments, "
                            f"got {spikes.shape[0]}")
        line = datasets.channel_counts(spikes, self.channels, self.cols)
        return datasets.friction_features(line, p["compression"],
                                          p["fold"] and p["afferents"] == "central-line")

    def estimate(self, spikes: np.ndarray) -> float:
        """The estimated mu of the press's spikes (dense bool [increments, units])."""
        x = self.inputs(spikes)
        if x.size != self.n_inputs:
            raise ModelFileError(f"friction model: expects {self.n_inputs} inputs, the press "
                                 f"gives {x.size}")
        return float(self._net(x.astype(np.float64)))


class SlipEstimator:
    """Slipping share of one digit's contact from its recent FA-I/SA-I spikes (§5.3 network).

    :meth:`update` takes each :class:`SpikeBlock` of the digit's population in order
    and returns the share estimated from the spikes of the last ``window_s`` (the
    model's feature parameter), i.e. at the end of the block.
    """

    def __init__(self, model, meta: dict[str, Any], units: np.ndarray, dt: float,
                 pitch_m: float = 1e-3) -> None:
        self.params = meta["features"]
        self.meta = meta
        if self.params.get("afferents") == "forces":
            raise ModelFileError("slip model: it reads taxel forces, SlipEstimator feeds "
                                 "spikes (protocol thesis-forces has no run-time estimator)")
        cols = int(units["col"].max()) + 1
        self.n_channels = 2 * cols
        if int(meta["n_inputs"]) != self.n_channels:
            raise ModelFileError(f"slip model: expects {meta['n_inputs']} inputs, a "
                                 f"{cols}-column grid gives {self.n_channels}")
        self.channels = _check_units(units, pitch_m, self.params, self.n_channels)
        self.n_units = int(units.size)
        self.dt = float(dt)
        self.window = max(1, int(round(self.params["window_s"] / self.dt)))
        self._net = _NumpyMLP(model)
        self.reset()

    @classmethod
    def from_file(cls, path: str | Path | None, units: np.ndarray, dt: float = 1e-3,
                  pitch_m: float = 1e-3, protocol: str = "thesis") -> SlipEstimator:
        """Load ``path`` (default: the committed ``models/slip-<protocol>.pt``)."""
        path = path or model_paths("slip", protocol)["trial"]
        model, meta = _load(path, "slip")
        return cls(model, meta, units, dt, pitch_m)

    def reset(self) -> None:
        """Forget the spikes seen so far (a new grasp, a scene reset)."""
        self._ring = np.zeros((self.window, self.n_channels), np.float64)
        self._sum = np.zeros(self.n_channels, np.float64)
        self._pos = 0
        self.share: float | None = None

    def _push(self, counts: np.ndarray) -> None:
        """Append bins [n, channels] of counts to the window."""
        n = counts.shape[0]
        if n >= self.window:
            self._ring[:] = counts[-self.window:]
            self._pos = 0
            self._sum = self._ring.sum(axis=0)
            return
        idx = (self._pos + np.arange(n)) % self.window
        self._sum += counts.sum(axis=0) - self._ring[idx].sum(axis=0)
        self._ring[idx] = counts
        self._pos = int((self._pos + n) % self.window)

    def update(self, block) -> float:
        """Add a :class:`SpikeBlock`'s spikes; the estimated share at its end."""
        if block.n_units != self.n_units:
            raise UserError(f"spike block: {block.n_units} units, the estimator was built "
                            f"for {self.n_units}")
        if abs(block.dt - self.dt) > 1e-9 * max(1.0, self.dt):
            raise UserError(f"spike block: dt {block.dt:g} s, expected {self.dt:g} s")
        counts = np.zeros((block.n_bins, self.n_channels), np.float64)
        ch = self.channels[block.unit_index]
        keep = ch >= 0
        np.add.at(counts, (block.bin_index[keep], ch[keep]), 1.0)
        self._push(counts)
        self.share = float(self._net(self._sum))
        return self.share

    def window_counts(self) -> np.ndarray:
        """The current network input: spike counts per channel over the window."""
        return self._sum.copy()
