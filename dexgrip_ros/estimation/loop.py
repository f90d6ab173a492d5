"""Slip, in-loop protocol: splits, onset and false-alarm scoring, training, run time.

The data (features, trials, cache) are :mod:`dexgrip_ros.estimation.loopdata`.
Models are the package's MLP (logistic output) trained with the seeded L-BFGS of
:mod:`~dexgrip_ros.estimation.training`; :class:`LoopSlipEstimator` is the
run-time core the estimator node calls every control tick per digit (its input in one
numba call, :mod:`~dexgrip_ros.estimation.loopkernel`; the forward pass numpy).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from dexgrip_ros.errors import UserError
from dexgrip_ros.estimation import datasets, evaluation, loopdata
from dexgrip_ros.estimation.loopdata import (
    PROTOCOL,
    default_params,
    get,
    n_channels,
    n_features,
    unit_channels,
    window_bins,
)
from dexgrip_ros.estimation.models import ModelFileError, load_model, save_model
from dexgrip_ros.estimation.training import TrainConfig, train

#: two hidden layers of 64 fitted by Adam (40 epochs of minibatches of 512, float32) on
#: the 1500 lifts (docs/ESTIMATION.md "Slip, in-loop protocol": the 16 tanh units of
#: L-BFGS on 300 lifts fitted their training lifts almost as badly as the held-out ones)
TRAIN = TrainConfig(hidden=(64, 64), l2=0.0, restarts=1, optimizer="adam", epochs=40,
                    batch=512, lr=3e-3, dtype="float32")
#: the fit reads every FIT_STRIDE-th tick of the training lifts (2 halved the L-BFGS fit
#: of the 16 units; Adam's epochs over every tick fit better in the same time); the
#: threshold and the training metrics use every tick
FIT_STRIDE = 1
#: the committed test set (``slip-loop.testset.npz``) keeps, of the trial split, the
#: TESTSET_TRIALS held-out lifts of the lowest index and, of the pattern split, the
#: held-out ticks of the lifts below TESTSET_PATTERN_TRIALS (the whole held-out set of
#: 1500 lifts is ~5x the file); its metrics are stored beside the full test's
#: (``testset`` in the metrics JSON) and checked by check_committed
TESTSET_TRIALS = 60
TESTSET_PATTERN_TRIALS = 300
THRESHOLD = 0.1          # slip onset: ground truth and estimate crossing this share
ONSET_EARLY_TICKS = 3    # an estimate crossing up to 30 ms before the truth counts
ONSET_MAX_TICKS = 10     # ... and up to 100 ms after; later is a miss
QUIET_TICKS = 10         # an onset follows >= 100 ms below the threshold
#: candidate thresholds of the estimate (chosen on the training lifts)
THRESHOLDS = (0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.5)
TEST_SHARE = 0.2
SPLIT_SEED = 0
#: The slip alarm's onset rule: it starts at a tick whose estimate reaches the threshold
#: *and* has risen by at least RISE since the lowest estimate of the RISE_TICKS ticks
#: before; it lasts while the estimate stays at or above RELEASE x threshold. An
#: estimate resting on a plateau near the threshold (the loading's Cattaneo annulus left
#: behind, docs/ESTIMATION.md) then no longer dithers in and out of alarm; a slip's
#: FA-I burst lifts the estimate by far more than RISE within a tick. Chosen on the
#: training lifts (docs/ESTIMATION.md "Slip, in-loop protocol"); RISE = 0 and RELEASE =
#: 1 give the plain crossing of the threshold.
RISE = 0.1
RISE_TICKS = 3
RELEASE = 1.0


def alarm_series(est: np.ndarray, threshold: float, release: float = RELEASE,
                 rise: float = RISE, rise_ticks: int = RISE_TICKS) -> np.ndarray:
    """The slip alarm at every tick of one (lift, digit) series of estimates.

    Starts at a tick whose estimate is >= ``threshold`` and exceeds the lowest estimate
    of the ``rise_ticks`` ticks before it (those available) by >= ``rise``; stays on
    while the estimate is >= ``release`` x ``threshold``. The same rule as
    :meth:`LoopSlipEstimator.update`.
    """
    e = np.asarray(est, float)
    out = np.zeros(e.size, bool)
    on, off = float(threshold), float(threshold) * float(release)
    state = False
    for i in range(e.size):
        v = e[i]
        if state:
            state = v >= off
        else:
            state = v >= on and (rise <= 0.0 or v - e[max(0, i - rise_ticks):i + 1].min() >= rise)
        out[i] = state
    return out


# ------------------------------------------------------------------ splits, metrics
def split_masks(ds: datasets.Dataset, split: str, seed: int = SPLIT_SEED
                ) -> tuple[np.ndarray, np.ndarray]:
    """(train, test) masks: ``trial`` holds out whole lifts, ``pattern`` random ticks."""
    rng = np.random.default_rng(seed)
    if split == "pattern":
        return evaluation.split_masks(ds, "pattern", seed)
    if split != "trial":
        raise ValueError(f"unknown split {split!r}")
    n = ds.n_trials
    test_trials = rng.permutation(n)[:max(1, int(round(TEST_SHARE * n)))]
    test = np.isin(ds.trial, test_trials)
    return ~test, test


def _sequences(trial, digit, tick):
    order = np.lexsort((tick, digit, trial))
    key = trial[order].astype(np.int64) * 2 + digit[order]
    cuts = np.flatnonzero(np.diff(key)) + 1
    return np.split(order, cuts)


def loop_metrics(est: np.ndarray, y: np.ndarray, trial: np.ndarray, digit: np.ndarray,
                 tick: np.ndarray, hold: np.ndarray, tick_s: float = 0.010,
                 threshold: float = THRESHOLD, release: float = RELEASE, rise: float = RISE,
                 rise_ticks: int = RISE_TICKS) -> dict[str, Any]:
    """Onset latency and false alarms per (lift, digit) time series.

    An *onset* is a tick where the true share reaches ``THRESHOLD`` after at least
    ``QUIET_TICKS`` consecutive ticks below it; its latency is the first tick from
    ``ONSET_EARLY_TICKS`` before it where the slip alarm (:func:`alarm_series` of the
    estimate with ``threshold``, ``release``, ``rise``, ``rise_ticks``) is on (a miss if none within
    ``ONSET_MAX_TICKS`` after). A *false alarm* is a start of the alarm at a
    steady-hold tick whose true share is below ``THRESHOLD``; rate per 10 s of such
    hold. With ``release`` = 1 and ``rise`` = 0 the alarm is the estimate at or above the
    threshold.
    """
    lat, missed, fa, hold_ticks = [], 0, 0, 0
    for idx in _sequences(trial, digit, tick):
        e, t, tk, h = est[idx], y[idx], tick[idx], hold[idx]
        alarm = alarm_series(e, threshold, release, rise, rise_ticks)
        above = t >= THRESHOLD
        for i in range(QUIET_TICKS, len(t)):
            if above[i] and not above[i - QUIET_TICKS:i].any() and \
                    tk[i] - tk[i - QUIET_TICKS] == QUIET_TICKS:
                lo = max(0, i - ONSET_EARLY_TICKS)
                hit = np.flatnonzero(alarm[lo:i + ONSET_MAX_TICKS + 1])
                if hit.size:
                    lat.append((lo + hit[0] - i) * tick_s * 1e3)
                else:
                    missed += 1
        quiet = h & (t < THRESHOLD)
        hold_ticks += int(quiet.sum())
        start = np.zeros(len(e), bool)
        start[1:] = alarm[1:] & ~alarm[:-1]
        fa += int((start & quiet).sum())
    n_on = len(lat) + missed
    hold_s = hold_ticks * tick_s
    return {"threshold": threshold, "release": release, "rise": rise,
            "rise_ticks": rise_ticks, "onsets": n_on,
            "onsets_detected": len(lat),
            # None where there is nothing to measure (the pattern split's scattered ticks)
            "onset_latency_ms_median": float(np.median(lat)) if lat else None,
            "onset_latency_ms_p90": float(np.percentile(lat, 90)) if lat else None,
            "false_alarms": fa, "steady_hold_s": hold_s,
            "false_alarms_per_10s": float(fa / hold_s * 10.0) if hold_s else None}


# ------------------------------------------------------------------ train / evaluate
def model_paths(directory: Path | None = None) -> dict[str, Path]:
    from dexgrip_ros.estimation.pipeline import model_paths as paths

    return paths("slip", PROTOCOL, directory)


def feature_params(params: dict[str, Any]) -> dict[str, Any]:
    """The parameters that define the inputs (not the trial grid)."""
    keys = ("task", "protocol", "tick_s", "window_s", "halves", "regions_mm", "afferents",
            "taxel_forces", "sensor_noise_n", "contact_n", "ratio_levels", "memory_ticks")
    return {k: params[k] for k in keys if k in params}


def _side(ds: datasets.Dataset, mask: np.ndarray) -> dict[str, np.ndarray]:
    return {"trial": ds.trial[mask], "digit": ds.extra["digit"][mask],
            "tick": ds.extra["tick"][mask], "hold": ds.extra["hold"][mask]}


def score(model, X, y, side, tick_s, threshold: float = THRESHOLD,
          out: np.ndarray | None = None) -> dict[str, Any]:
    """Regression metrics and :func:`loop_metrics` of ``model`` on (X, y)."""
    out = model.predict(X) if out is None else out
    m = evaluation.metrics(out, y)
    m.update(loop_metrics(out, y, side["trial"], side["digit"], side["tick"], side["hold"],
                          tick_s, threshold))
    return m


def choose_threshold(out: np.ndarray, y: np.ndarray, side: dict[str, np.ndarray],
                     tick_s: float) -> tuple[float, list[dict[str, Any]]]:
    """The estimate's onset threshold, chosen on *training* lifts.

    Of :data:`THRESHOLDS`, those whose median onset latency is <= 20 ms with >= 75 %
    of the onsets detected; of these the lowest with <= 1 false alarm per 10 s of
    hold, else the one with the fewest false alarms (else the lowest threshold).
    """
    rows = []
    for th in THRESHOLDS:
        m = loop_metrics(out, y, side["trial"], side["digit"], side["tick"], side["hold"],
                         tick_s, th)
        rows.append(m)
    ok = [m for m in rows if m["onsets_detected"] and m["onset_latency_ms_median"] <= 20.0
          and m["onsets_detected"] >= 0.75 * m["onsets"]]
    if not ok:
        return THRESHOLD, rows
    ok = [m for m in ok if m["false_alarms_per_10s"] is not None] or ok
    quiet = [m for m in ok if (m["false_alarms_per_10s"] or 0.0) <= 1.0]
    best = quiet[0] if quiet else min(ok, key=lambda m: m["false_alarms_per_10s"] or 0.0)
    return float(best["threshold"]), rows


def train_loop(directory: Path | None = None, cfg: TrainConfig | None = None,
               jobs: int | None = None, params: dict[str, Any] | None = None,
               cache: Path | None = None) -> dict[str, Any]:
    """Fit the trial- and pattern-split models; write models, metrics JSON, test set."""
    import time

    params = params or default_params()
    cfg = cfg or TRAIN
    ds = get(params, cache, jobs)
    paths = model_paths(directory)
    meta = {"task": "slip", "protocol": PROTOCOL, "features": feature_params(params),
            "dataset_code_version": loopdata.code_version(), "train_config": cfg.to_dict()}
    doc: dict[str, Any] = {"task": "slip", "protocol": PROTOCOL,
                           "dataset": {"params": params, "code_version": loopdata.code_version(),
                                       "n_patterns": int(ds.y.size), "n_trials": ds.n_trials},
                           "split_seed": SPLIT_SEED, "splits": {}, "training": {},
                           "targets": {"mae": 0.03, "onset_latency_ms_median": 20.0,
                                       "false_alarms_per_10s": 1.0}}
    arrays: dict[str, np.ndarray] = {}
    for split in ("trial", "pattern"):
        tr, te = split_masks(ds, split)
        fit = tr & (ds.extra["tick"] % FIT_STRIDE == 0)
        t0, c0 = time.perf_counter(), time.process_time()
        model, report = train(ds.X[fit], ds.y[fit], "logistic", cfg)
        report["train_time_s"] = time.perf_counter() - t0
        report["train_cpu_s"] = time.process_time() - c0
        report["fit_tick_stride"] = FIT_STRIDE
        report["fit_patterns"] = int(fit.sum())
        out_tr = model.predict(ds.X[tr])
        th, rows = choose_threshold(out_tr, ds.y[tr], _side(ds, tr), params["tick_s"])
        report["threshold_search_train"] = rows
        save_model(model, paths[split], {**meta, "split": split, "onset_threshold": th})
        doc["splits"][split] = {
            "onset_threshold": th,
            "train": score(model, ds.X[tr], ds.y[tr], _side(ds, tr), params["tick_s"], th,
                           out_tr),
            "test": score(model, ds.X[te], ds.y[te], _side(ds, te), params["tick_s"], th),
            "test_trials": int(np.unique(ds.trial[te]).size)}
        doc["training"][split] = report
        kept = testset_mask(ds, te, split)
        doc["splits"][split]["testset"] = score(model, ds.X[kept], ds.y[kept],
                                                _side(ds, kept), params["tick_s"], th)
        arrays[f"X_{split}"] = ds.X[kept]
        arrays[f"y_{split}"] = ds.y[kept]
        for k, v in _side(ds, kept).items():
            arrays[f"{k}_{split}"] = v
    np.savez_compressed(paths["testset"], **arrays)
    paths["metrics"].write_text(json.dumps(doc, indent=1, allow_nan=False) + "\n")
    return doc


def testset_mask(ds: datasets.Dataset, test: np.ndarray, split: str) -> np.ndarray:
    """The test patterns the committed test set keeps (:data:`TESTSET_TRIALS`)."""
    if split == "trial":
        lifts = np.unique(ds.trial[test])[:TESTSET_TRIALS]
        return test & np.isin(ds.trial, lifts)
    return test & (ds.trial < TESTSET_PATTERN_TRIALS)


def _load_checked(path: Path, params: dict[str, Any], n_features: int):
    from dexgrip_ros.estimation.models import check_inputs

    model, meta = load_model(path)
    check_inputs(meta, path, "slip", feature_params(params), n_features)
    return model, float(meta.get("onset_threshold", THRESHOLD))


def evaluate_loop(directory: Path | None = None, jobs: int | None = None,
                  cache: Path | None = None, cached_only: bool = False,
                  params: dict[str, Any] | None = None) -> tuple[dict[str, Any], dict]:
    """Metrics of the saved loop models on their splits' test lifts (dataset from cache)."""
    params = params or default_params()
    ds = get(params, cache, jobs, regenerate=not cached_only)
    paths = model_paths(directory)
    doc: dict[str, Any] = {"task": "slip", "protocol": PROTOCOL, "split": "trial", "splits": {}}
    panels = {}
    for split in ("pattern", "trial"):
        model, th = _load_checked(paths[split], params, ds.X.shape[1])
        _, te = split_masks(ds, split)
        out = model.predict(ds.X[te])
        m = score(model, ds.X[te], ds.y[te], _side(ds, te), params["tick_s"], th, out)
        kept = testset_mask(ds, te, split)
        m["testset"] = score(model, ds.X[kept], ds.y[kept], _side(ds, kept),
                             params["tick_s"], th, out[kept[te]])
        doc["splits"][split] = m
        panels[f"{split} split (test)"] = (out, ds.y[te], m)
    doc.update(doc["splits"]["trial"])
    return doc, panels


def check_committed(directory: Path | None = None) -> dict[str, dict[str, Any]]:
    """Recompute the committed test metrics from the committed models and test sets."""
    paths = model_paths(directory)
    if not paths["metrics"].is_file():
        raise UserError(f"{paths['metrics']}: not found (run dexgrip train slip --protocol loop)")
    doc = json.loads(paths["metrics"].read_text())
    tick_s = doc["dataset"]["params"]["tick_s"]
    with np.load(paths["testset"], allow_pickle=False) as z:
        a = {k: z[k] for k in z.files}
    out = {}
    for split in ("trial", "pattern"):
        model, meta = load_model(paths[split])
        side = {k: a[f"{k}_{split}"] for k in ("trial", "digit", "tick", "hold")}
        out[split] = score(model, a[f"X_{split}"], a[f"y_{split}"], side, tick_s,
                           float(meta["onset_threshold"]))
        # the stored test set's own metrics (the whole test's where the set is all of it)
        out[split]["committed"] = doc["splits"][split].get("testset",
                                                           doc["splits"][split]["test"])
    return out


# ------------------------------------------------------------------ run time
def check_meta(meta: dict[str, Any]) -> dict[str, Any]:
    """The feature parameters of a loop slip model's metadata; ModelFileError if not one."""
    feats = meta.get("features")
    if meta.get("task") != "slip" or not isinstance(feats, dict) or \
            feats.get("protocol") != PROTOCOL:
        raise ModelFileError(f"loop slip model: a {meta.get('task')}/"
                             f"{(feats or {}).get('protocol')} model, not slip/{PROTOCOL}")
    return feats


class LoopSlipEstimator:
    """One digit's slipping share every tick, from its spike blocks (numpy and numba).

    Built from the digit's unit table (:class:`dexgrip_ros.core.sensing.UnitTable`, as
    ``msgconv.spikes_from_msg`` decodes it, or the population's structured ``units``);
    :meth:`update` takes each :class:`SpikeBlock` in order and returns the share at its
    end from the last ``window_s`` of spikes (the dataset's :func:`window_features`).
    :meth:`reset` on a scene reset or a new grasp.

    The network's input of each update (:attr:`inputs`) is the dataset's
    (``loopdata.window_features``, ``force_features``, ``memory_features``) for that one
    pattern, computed incrementally in one compiled call
    (:func:`dexgrip_ros.estimation.loopkernel.tick_inputs`, bit for bit the dataset's
    numbers, tested); the network's forward pass is numpy's
    (:class:`~dexgrip_ros.estimation.inference._NumpyMLP`).
    """

    #: spare rows of the spike and force-memory buffers (compacted once per this many)
    _SPARE = 256

    def __init__(self, model, meta: dict[str, Any], units, dt: float = 1e-3) -> None:
        from dexgrip_ros.estimation import loopkernel
        from dexgrip_ros.estimation.inference import _NumpyMLP

        self.params = feats = check_meta(meta)
        if int(meta["n_inputs"]) != n_features(feats):
            raise ModelFileError(f"loop slip model: expects {meta['n_inputs']} inputs, its "
                                 f"features give {n_features(feats)}")
        self.uses_forces = bool(feats.get("taxel_forces"))
        #: the force memory's windows (ticks); empty: the model has no memory
        self._windows = np.array([int(w) for w in feats.get("memory_ticks") or ()]
                                 if self.uses_forces else [], np.int64)
        if (self._windows < 0).any():
            raise ModelFileError("loop slip model: memory_ticks must be >= 0")
        self._memory = int(self._windows.max(initial=0))
        #: share above which the digit is taken to slip (chosen on the training lifts)
        self.threshold = float(meta.get("onset_threshold", THRESHOLD))
        if hasattr(units, "unit_class"):
            cls, x, y = units.unit_class, units.x_m, units.y_m
        else:
            cls, x, y = units["cls"], units["x_m"], units["y_m"]
        self.channels = np.ascontiguousarray(unit_channels(cls, x, y, feats), np.int64)
        self.n_units = int(self.channels.size)
        self.n_channels = n_channels(feats)
        self.dt = float(dt)
        self.window = window_bins(feats, self.dt)
        self._halves = int(feats["halves"])
        self._tick_bins = max(1, int(round(float(feats.get("tick_s", 0.01)) / self.dt)))
        self._contact_n = float(feats["contact_n"])
        self._levels = np.ascontiguousarray(feats["ratio_levels"] if self.uses_forces
                                            else [], np.float64)
        self._n_inputs = n_features(feats)
        self._no_taxels = np.zeros((0, 1, 1), np.float32)
        self._net = _NumpyMLP(model)
        self._kernel = loopkernel.tick_inputs
        loopkernel.warm_up()
        self.reset()

    @classmethod
    def from_file(cls, path: str | Path | None, units, dt: float = 1e-3) -> LoopSlipEstimator:
        """Load ``path`` (default: the committed ``models/slip-loop.pt``)."""
        from dexgrip_ros.estimation.modelfile import read_weights

        weights, meta = read_weights(path or model_paths()["trial"])   # numpy, no torch
        return cls(weights, meta, units, dt)

    def reset(self) -> None:
        """Forget the window (scene reset, new grasp)."""
        from dexgrip_ros.estimation import loopkernel as K

        W = self.window
        # spike counts per (bin, channel), oldest first; the window is the W rows that
        # end at st[S_END] (bins before the reset count as empty)
        self._spikes = np.zeros((W + max(self._SPARE, W), self.n_channels), np.int64)
        # force memory: P, |Q|/P at the tick ends since the reset (the newest
        # max(memory_ticks) + 1 of them are read) and their largest since the reset
        self._heads = np.zeros((self._memory + 1 + self._SPARE, 2))
        self._top = np.zeros(2)
        self._work = np.zeros((3, 1))           # the taxel frame's rows (sized on use)
        self._state = np.zeros(K.N_STATE, np.int64)
        self._state[K.S_END] = W
        #: the network's input of the last update
        self.inputs = np.zeros(self._n_inputs)
        self.share: float | None = None
        #: the slip alarm (:func:`alarm_series`'s rule) and whether it started at the
        #: last update
        self.slipping = False
        self.onset = False
        self._bins = 0
        self._recent: list[tuple[int, float]] = []     # (end bin, share) of past updates

    def update(self, block, taxels=None) -> float:
        """Add a spike block's bins to the window; the share at the block's end.

        ``taxels``: the digit's latest :class:`~dexgrip_ros.core.sensing.TaxelBlock`
        (its last sample is read, and for the force memory the samples that end a
        control tick), needed when the model reads taxel forces.
        """
        if block.n_units != self.n_units:
            raise UserError(f"spike block: {block.n_units} units, the estimator was built "
                            f"for {self.n_units}")
        if abs(block.dt - self.dt) > 1e-9 * max(1.0, self.dt):
            raise UserError(f"spike block: dt {block.dt:g} s, expected {self.dt:g} s")
        if self.uses_forces:
            if taxels is None:
                raise UserError("loop slip model reads taxel forces: update(block, taxels) "
                                "needs the digit's latest taxel block")
            normal, sx, sy = taxels.normal_n, taxels.shear_x_n, taxels.shear_y_n
            if normal.shape[0] == 0:
                raise UserError("taxel block: no samples")
            if self._work.shape[1] != normal.shape[1] * normal.shape[2]:
                self._work = np.zeros((3, normal.shape[1] * normal.shape[2]))
        else:
            normal = sx = sy = self._no_taxels
        if self._kernel(block.bin_index, block.unit_index, int(block.n_bins), self.channels,
                        self._spikes, self.window, self._halves, normal, sx, sy,
                        self._contact_n, self._levels, self._tick_bins, self._windows,
                        self._heads, self._top, self._work, self._state, self.inputs):
            raise UserError(f"spike block: spike indices out of range (unit < "
                            f"{self.n_units}, bin < {block.n_bins} expected)")
        self.share = float(self._net(self.inputs))
        self._alarm(int(block.n_bins))
        return self.share

    def _alarm(self, n_bins: int) -> None:
        """Advance the slip alarm by :func:`alarm_series`'s rule.

        "The ticks before" are the updates of the last ``RISE_TICKS`` control ticks (the
        node updates once per tick).
        """
        self._bins += n_bins
        horizon = self._bins - RISE_TICKS * self._tick_bins
        self._recent = [(b, v) for b, v in self._recent if b >= horizon]
        low = min([v for _, v in self._recent], default=self.share)
        self._recent.append((self._bins, self.share))
        was = self.slipping
        if was:
            self.slipping = self.share >= self.threshold * RELEASE
        else:
            self.slipping = self.share >= self.threshold and \
                (RISE <= 0.0 or self.share - min(low, self.share) >= RISE)
        self.onset = self.slipping and not was
