"""Friction, in-grasp protocol: inputs, splits, training, evaluation, run time.

The data (trials through the preload, raw features, cache) are
:mod:`dexgrip_ros.estimation.graspdata`. The model is the package's MLP (linear
output) trained with the seeded L-BFGS of :mod:`~dexgrip_ros.estimation.training`, one
pattern per digit and grasp: the digit's spikes over the preload's friction window ->
the mu of the face it touches. :class:`GraspFrictionEstimator` is the numpy run-time
core the estimator node and the in-process closed loop call once per digit and grasp.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from dexgrip_ros.errors import UserError
from dexgrip_ros.estimation import datasets, evaluation, graspdata
from dexgrip_ros.estimation.graspdata import (
    FORCE_KEYS,
    N_CLASSES,
    PROTOCOL,
    SOURCES,
    select,
    unit_channels,
)
from dexgrip_ros.estimation.models import ModelFileError, check_inputs, load_model, save_model
from dexgrip_ros.estimation.training import TrainConfig, train

#: What the network reads (chosen on a validation split inside the training trials,
#: docs/ESTIMATION.md "Friction, in-grasp protocol").
INPUTS: dict[str, Any] = {"sources": ["FA_I"], "ticks": [1, 12], "compress": 1, "log": False}
TRAIN = TrainConfig(hidden=3, l2=1e-4, restarts=4)
SPLIT_SEED = 0
MU_TEST_SHARE = 0.2        # of the inner mu grid values, one per stratum
OBJECT_TEST_SHARE = 0.2    # of the (mass, size, angle) combinations
PATTERN_TEST_SHARE = 0.1
TARGET_MAE = 0.05


def window_ticks(params: dict[str, Any]) -> int:
    return graspdata.preload_params(params).window_ticks


def feature_params(params: dict[str, Any], inputs: dict[str, Any] | None = None
                   ) -> dict[str, Any]:
    """What defines the network's inputs: rings, pitch, the preload, the chosen inputs."""
    return {"task": "friction", "protocol": PROTOCOL, "rings": params["rings"],
            "pitch_m": 1e-3, "samples_per_tick": 10,
            "preload": graspdata.preload_params(params).to_dict(),
            "inputs": json.loads(json.dumps(inputs or INPUTS))}


def n_features(feats: dict[str, Any]) -> int:
    inp = feats["inputs"]
    t0, t1 = inp["ticks"]
    return len(inp["sources"]) * ((t1 - t0 + 1) // int(inp.get("compress", 1))) * feats["rings"]


def check_input_choice(inputs: dict[str, Any], window: int) -> None:
    bad = [s for s in inputs["sources"] if s not in SOURCES]
    if bad or not inputs["sources"]:
        raise UserError(f"grasp inputs: unknown sources {bad} (known: {', '.join(SOURCES)})")
    t0, t1 = inputs["ticks"]
    if not 1 <= t0 <= t1 <= window:
        raise UserError(f"grasp inputs: ticks {t0}..{t1} outside the window 1..{window}")


def inputs_of(ds: datasets.Dataset, inputs: dict[str, Any] | None = None) -> np.ndarray:
    """The network inputs of every pattern of the grasp dataset ``ds``."""
    inputs = inputs or INPUTS
    W = window_ticks(ds.params)
    check_input_choice(inputs, W)
    return select(ds.X, inputs, ds.params["rings"], W)


# ------------------------------------------------------------------ splits
def object_key(ds: datasets.Dataset) -> np.ndarray:
    """The (mass, size, angle) combination of every trial, as one integer."""
    t = ds.trials
    masses = np.asarray(ds.params["mass_kg"], float)
    angles = np.asarray(ds.params["angles_deg"], float)
    mi = np.searchsorted(masses, t["mass_kg"])
    ai = np.searchsorted(angles, t["angle_deg"])
    return (mi * len(ds.params["sizes_m"]) + t["size"]) * len(angles) + ai


def split_masks(ds: datasets.Dataset, split: str, seed: int = SPLIT_SEED
                ) -> tuple[np.ndarray, np.ndarray]:
    """(train, test) masks over the patterns (one per digit and trial).

    ``pattern``: a random 10 % of the patterns. ``trial``: a random 20 % of the inner
    mu grid values (one per stratum, never an end) and 20 % of the (mass, size, angle)
    combinations are held out; test patterns are the digits whose face mu is held out
    on a held-out object, training patterns those of trials with neither face on a
    held-out mu and an object not held out (the rest is used by neither).
    """
    rng = np.random.default_rng(seed)
    P = ds.y.size
    if split == "pattern":
        test = np.zeros(P, bool)
        test[rng.permutation(P)[:max(1, int(round(PATTERN_TEST_SHARE * P)))]] = True
        return ~test, test
    if split != "trial":
        raise ValueError(f"unknown split {split!r}")
    mus = datasets.mu_values(ds.params)
    inner = mus[1:-1]
    n_mu = max(1, int(round(MU_TEST_SHARE * inner.size)))
    strata = np.array_split(np.arange(inner.size), n_mu)
    test_mu = np.round([inner[rng.choice(s)] for s in strata], 6)
    keys = object_key(ds)
    combos = np.unique(keys)
    n_obj = max(1, int(round(OBJECT_TEST_SHARE * combos.size)))
    test_obj = rng.permutation(combos)[:n_obj]
    t_mu = np.round(ds.trials["mu"], 6)
    t_muf = np.round(ds.trials["mu_finger"], 6)
    trial_has_test_mu = np.isin(t_mu, test_mu) | np.isin(t_muf, test_mu)
    trial_test_obj = np.isin(keys, test_obj)
    tr = ~trial_has_test_mu[ds.trial] & ~trial_test_obj[ds.trial]
    te = np.isin(np.round(ds.y.astype(np.float64), 6), test_mu) & trial_test_obj[ds.trial]
    return tr, te


def held_out(ds: datasets.Dataset, seed: int = SPLIT_SEED) -> dict[str, Any]:
    """The trial split's held-out mu values and number of object combinations."""
    _, te = split_masks(ds, "trial", seed)
    keys = object_key(ds)
    return {"test_mu": sorted({round(float(m), 6) for m in ds.y[te]}),
            "test_objects": int(np.unique(keys[ds.trial[te]]).size),
            "objects": int(np.unique(keys).size)}


# ------------------------------------------------------------------ train / evaluate
def model_paths(directory: Path | None = None) -> dict[str, Path]:
    from dexgrip_ros.estimation.pipeline import model_paths as paths

    return paths("friction", PROTOCOL, directory)


def _per_mu(y: np.ndarray, out: np.ndarray) -> list[dict[str, float]]:
    rows = []
    for mu in np.unique(np.round(y.astype(np.float64), 6)):
        sel = np.round(y.astype(np.float64), 6) == mu
        rows.append({"mu": float(mu), "mean_output": float(np.mean(out[sel])),
                     "mae": float(np.mean(np.abs(out[sel] - y[sel]))), "n": int(sel.sum())})
    return rows


def train_grasp(directory: Path | None = None, cfg: TrainConfig | None = None,
                jobs: int | None = None, params: dict[str, Any] | None = None,
                cache: Path | None = None, inputs: dict[str, Any] | None = None
                ) -> dict[str, Any]:
    """Fit the trial- and pattern-split models; write models, metrics JSON, test set."""
    params = params or graspdata.default_params()
    cfg = cfg or TRAIN
    inputs = inputs or INPUTS
    ds = graspdata.get(params, cache, jobs)
    X = inputs_of(ds, inputs)
    paths = model_paths(directory)
    feats = feature_params(params, inputs)
    meta = {"task": "friction", "protocol": PROTOCOL, "features": feats,
            "dataset_code_version": graspdata.code_version(), "train_config": cfg.to_dict()}
    doc: dict[str, Any] = {"task": "friction", "protocol": PROTOCOL,
                           "dataset": {"params": params, "code_version": graspdata.code_version(),
                                       "n_patterns": int(ds.y.size), "n_trials": ds.n_trials},
                           "features": feats, "split_seed": SPLIT_SEED, "splits": {},
                           "training": {}, "held_out": held_out(ds),
                           "targets": {"mae": TARGET_MAE}}
    arrays: dict[str, np.ndarray] = {}
    for split in ("trial", "pattern"):
        tr, te = split_masks(ds, split)
        t0 = time.perf_counter()
        model, report = train(X[tr], ds.y[tr], "linear", cfg)
        report["train_time_s"] = time.perf_counter() - t0
        save_model(model, paths[split], {**meta, "split": split})
        out = model.predict(X[te])
        doc["splits"][split] = {
            "train": evaluation.metrics(model.predict(X[tr]), ds.y[tr]),
            "test": evaluation.metrics(out, ds.y[te]),
            "test_trials": int(np.unique(ds.trial[te]).size),
            "per_mu": _per_mu(ds.y[te], out) if split == "trial" else None}
        doc["training"][split] = report
        arrays[f"X_{split}"] = X[te]
        arrays[f"y_{split}"] = ds.y[te]
        arrays[f"trial_{split}"] = ds.trial[te]
        arrays[f"digit_{split}"] = ds.extra["digit"][te]
    np.savez_compressed(paths["testset"], **arrays)
    paths["metrics"].write_text(json.dumps(doc, indent=1, allow_nan=False) + "\n")
    return doc


def _load_checked(path: Path, params: dict[str, Any], n: int):
    model, meta = load_model(path)
    feats = meta.get("features")
    inputs = feats.get("inputs") if isinstance(feats, dict) else None
    check_inputs(meta, path, "friction", feature_params(params, inputs), n)
    return model, inputs


def evaluate_grasp(directory: Path | None = None, jobs: int | None = None,
                   cache: Path | None = None, cached_only: bool = False,
                   params: dict[str, Any] | None = None) -> tuple[dict[str, Any], dict]:
    """Metrics of the saved grasp models on their splits' test patterns."""
    params = params or graspdata.default_params()
    ds = graspdata.get(params, cache, jobs, regenerate=not cached_only)
    paths = model_paths(directory)
    doc: dict[str, Any] = {"task": "friction", "protocol": PROTOCOL, "split": "trial",
                           "splits": {}, "held_out": held_out(ds)}
    panels = {}
    for split in ("pattern", "trial"):
        model, _ = load_model(paths[split])
        inputs = model_inputs(paths[split])
        X = inputs_of(ds, inputs)
        model, _ = _load_checked(paths[split], params, X.shape[1])
        _, te = split_masks(ds, split)
        out = model.predict(X[te])
        m = evaluation.metrics(out, ds.y[te])
        doc["splits"][split] = m
        if split == "trial":
            doc["per_mu"] = _per_mu(ds.y[te], out)
        panels[f"{split} split (test)"] = (out, ds.y[te], m)
    doc.update(doc["splits"]["trial"])
    doc["target_mae"] = TARGET_MAE
    return doc, panels


def model_inputs(path: Path) -> dict[str, Any]:
    _, meta = load_model(path)
    feats = meta.get("features")
    if not isinstance(feats, dict) or feats.get("protocol") != PROTOCOL or \
            not isinstance(feats.get("inputs"), dict):
        raise ModelFileError(f"model file {path}: not a friction/{PROTOCOL} model")
    return feats["inputs"]


def check_committed(directory: Path | None = None) -> dict[str, dict[str, Any]]:
    """Recompute the committed test metrics from the committed models and test sets."""
    paths = model_paths(directory)
    if not paths["metrics"].is_file():
        raise UserError(f"{paths['metrics']}: not found (run dexgrip train friction "
                        f"--protocol {PROTOCOL})")
    doc = json.loads(paths["metrics"].read_text())
    with np.load(paths["testset"], allow_pickle=False) as z:
        a = {k: z[k] for k in z.files}
    out = {}
    for split in ("trial", "pattern"):
        model, _ = load_model(paths[split])
        out[split] = evaluation.metrics(model.predict(a[f"X_{split}"]), a[f"y_{split}"])
        out[split]["committed"] = doc["splits"][split]["test"]
    return out


# ------------------------------------------------------------------ run time
class GraspFrictionEstimator:
    """The mu of one digit's face from its spikes over the preload's friction window.

    Built from the digit's unit table (:class:`dexgrip_ros.core.sensing.UnitTable`, as
    ``msgconv.spikes_from_msg`` decodes it, or the population's structured ``units``);
    :attr:`window_ticks` is the window's length in control ticks (ticks c+1 .. c+W
    after the contact tick c, :class:`~dexgrip_ros.control.preload.PreloadWindow`);
    :meth:`estimate` takes the window's SpikeBlocks of the digit, one per tick, in order.
    """

    def __init__(self, model, meta: dict[str, Any], units, dt: float = 1e-3,
                 preload=None) -> None:
        from dexgrip_ros.control.preload import PreloadParams
        from dexgrip_ros.estimation.inference import _NumpyMLP

        feats = meta.get("features")
        if meta.get("task") != "friction" or not isinstance(feats, dict) or \
                feats.get("protocol") != PROTOCOL:
            raise ModelFileError(f"grasp friction model: a {meta.get('task')}/"
                                 f"{(feats or {}).get('protocol')} model, not friction/"
                                 f"{PROTOCOL}")
        try:
            stored = PreloadParams(**feats["preload"])
            self.inputs = feats["inputs"]
            self.rings = int(feats["rings"])
            pitch = float(feats["pitch_m"])
            n_in = n_features(feats)
        except (KeyError, TypeError, ValueError) as exc:
            raise ModelFileError(f"grasp friction model: malformed features ({exc})") from None
        want = (preload or PreloadParams()).validate()
        if stored != want:
            diff = [f"{k} {v:g} != {getattr(want, k):g}" for k, v in stored.to_dict().items()
                    if v != getattr(want, k)]
            raise ModelFileError("grasp friction model: trained on another preload ("
                                 + ", ".join(diff) + ")")
        if int(meta["n_inputs"]) != n_in:
            raise ModelFileError(f"grasp friction model: expects {meta['n_inputs']} inputs, "
                                 f"its features give {n_in}")
        if any(s in FORCE_KEYS for s in self.inputs["sources"]):
            raise ModelFileError("grasp friction model: it reads taxel forces; the run-time "
                                 "estimator reads spikes only")
        self.params = feats
        #: ticks of the friction window (c+1 .. c+W)
        self.window_ticks = stored.window_ticks
        check_input_choice(self.inputs, self.window_ticks)
        if hasattr(units, "unit_class"):
            cls, x, y = units.unit_class, units.x_m, units.y_m
        else:
            cls, x, y = units["cls"], units["x_m"], units["y_m"]
        self.channels = unit_channels(cls, np.float32(x), np.float32(y), pitch, self.rings)
        if not (self.channels >= 0).any():
            raise UserError("unexpected unit table: no unit lies in the model's rings")
        self.n_units = int(self.channels.size)
        self.dt = float(dt)
        self.samples = int(feats["samples_per_tick"])
        self._net = _NumpyMLP(model)
        # graspdata.select is linear in the spike counts before its log1p: its matrix on the
        # window's count bins [tick, channel (+ 1 outside)] (integer sums: the same values);
        # a plain gather when every input is one bin
        W, R, nch = self.window_ticks, self.rings, N_CLASSES * self.rings
        nraw = len(SOURCES) * R
        self._lut = np.where(self.channels >= 0, self.channels, nch).astype(np.int64)
        self._offsets = np.arange(W, dtype=np.int64) * (nch + 1)
        self._nbins = W * (nch + 1)
        basis = np.zeros((self._nbins, W, nraw))
        for t in range(W):
            basis[t * (nch + 1) + np.arange(nch), t, np.arange(nch)] = 1.0
        M = select(basis.reshape(self._nbins, -1), {**self.inputs, "log": False}, R, W).T
        one = (M.sum(axis=1) == 1.0) & ((M == 0.0) | (M == 1.0)).all(axis=1)
        self._take = M.argmax(axis=1) if one.all() else None
        self._gather = None if one.all() else M.copy()
        self._log = bool(self.inputs.get("log"))

    @classmethod
    def from_file(cls, path: str | Path | None, units, dt: float = 1e-3, preload=None
                  ) -> GraspFrictionEstimator:
        """Load ``path`` (default: the committed ``models/friction-grasp.pt``)."""
        from dexgrip_ros.estimation.modelfile import read_weights

        model, meta = read_weights(path or model_paths()["trial"])     # numpy, no torch
        return cls(model, meta, units, dt, preload)

    def features(self, blocks) -> np.ndarray:
        """The network input of the window's spike blocks (one per tick, in order)."""
        blocks = list(blocks)
        if len(blocks) != self.window_ticks:
            raise UserError(f"friction window: {len(blocks)} spike blocks, expected "
                            f"{self.window_ticks} (one per tick)")
        for b in blocks:
            if b.n_units != self.n_units:
                raise UserError(f"spike block: {b.n_units} units, the estimator was built "
                                f"for {self.n_units}")
            if abs(b.dt - self.dt) > 1e-9 * max(1.0, self.dt):
                raise UserError(f"spike block: dt {b.dt:g} s, expected {self.dt:g} s")
        # one bincount over the window (graspdata.spike_counts per tick): bin tick * (nch + 1)
        # + channel, units outside the rings in each tick's last bin
        key = self._lut[np.concatenate([b.unit_index for b in blocks])]
        key += np.repeat(self._offsets, [b.unit_index.size for b in blocks])
        counts = np.bincount(key, minlength=self._nbins).astype(np.float64)
        x = counts[self._take] if self._gather is None else self._gather @ counts
        return np.log1p(x) if self._log else x

    def estimate(self, blocks) -> float:
        """The estimated mu of the digit's face from the window's spike blocks."""
        return float(self._net(self.features(blocks)))
