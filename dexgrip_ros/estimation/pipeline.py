"""Train and evaluate the estimators end to end (what ``dexgrip train|eval`` run).

``train_task`` generates (or loads) the protocol's dataset, fits one model per
split on its training part and writes, under ``models/``:

- ``<task>-<protocol>.pt``: the model trained on the *trial* split's training
  trials (the one to use: it was tested on trials it never saw);
  ``<task>-<protocol>-pattern.pt``: the thesis's pattern-split model;
- ``<task>-<protocol>.metrics.json``: train/test metrics of both splits, the
  dataset's parameters and code version, the training configuration;
- ``<task>-<protocol>.testset.npz``: both splits' test patterns with their trials'
  mu and seed, so the committed metrics can be checked without simulating anything
  (and a trial re-simulated to check that the code still makes the same data).
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from dexgrip_ros.errors import UserError
from dexgrip_ros.estimation import datasets, evaluation
from dexgrip_ros.estimation.models import check_inputs, load_model, save_model
from dexgrip_ros.estimation.training import TrainConfig, train

if TYPE_CHECKING:
    from dexgrip_ros.estimation.network import MLP

OUTPUT = {"friction": "linear", "slip": "logistic"}
#: Thesis results (pattern split, test set): §5.2, §5.4 and §5.3.
THESIS = {"friction": {"mae": 0.0853, "mse": 0.0118, "r": 0.981, "slope": 0.973,
                       "intercept": 0.0145, "n": 20},
          "slip": {"mae": 0.0178, "mse": 0.0016, "r": 0.998, "slope": 0.995,
                   "intercept": 0.00234, "n": 210}}
SPLIT_SEED = 0
#: Training configuration per (task, protocol) (the seed is the CLI's --seed, 0
#: committed). The L2 weight was chosen by a validation split *inside* the training
#: trials of the trial split (other mu, other seeds; docs/ESTIMATION.md).
TRAIN = {("friction", "thesis"): TrainConfig(l2=3e-3),
         ("friction", "thesis-rings"): TrainConfig(l2=1e-3),
         ("friction", "thesis-rings-slow"): TrainConfig(l2=1e-3),
         ("slip", "thesis"): TrainConfig(l2=1e-4),
         ("slip", "thesis-forces"): TrainConfig(l2=1e-6)}


def models_dir() -> Path:
    """The package's ``models/`` directory: the source tree, else the installed share."""
    import sys

    source = Path(__file__).resolve().parents[2] / "models"
    if source.is_dir():
        return source
    return Path(sys.prefix) / "share" / "dexgrip_ros" / "models"


def model_paths(task: str, protocol: str, directory: Path | None = None) -> dict[str, Path]:
    d = Path(directory or models_dir())
    base = f"{task}-{protocol}"
    return {"trial": d / f"{base}.pt", "pattern": d / f"{base}-pattern.pt",
            "metrics": d / f"{base}.metrics.json", "testset": d / f"{base}.testset.npz"}


def feature_params(params: dict[str, Any]) -> dict[str, Any]:
    """The parameters that define the inputs (all but the trial grid)."""
    return {k: v for k, v in params.items() if k not in ("mu", "seeds")}


def train_task(task: str, protocol: str = "thesis", directory: Path | None = None,
               cfg: TrainConfig | None = None, jobs: int | None = None,
               params: dict[str, Any] | None = None, cache: Path | None = None,
               ) -> dict[str, Any]:
    """Fit and save both splits' models of ``task``; returns the metrics document."""
    params = params or datasets.default_params(task, protocol)
    cfg = cfg or TRAIN[(task, protocol)]
    ds = datasets.get(params, cache, jobs=jobs)
    paths = model_paths(task, protocol, directory)
    doc: dict[str, Any] = {"task": task, "protocol": protocol,
                           "dataset": {"params": params, "code_version": datasets.code_version(),
                                       "n_patterns": int(ds.y.size), "n_trials": ds.n_trials},
                           "split_seed": SPLIT_SEED, "splits": {}, "training": {},
                           "thesis_pattern_split": THESIS[task]}
    test_arrays: dict[str, np.ndarray] = {}
    meta = {"task": task, "protocol": protocol, "features": feature_params(params),
            "dataset_code_version": datasets.code_version(), "train_config": cfg.to_dict()}
    for split in ("trial", "pattern"):
        tr, te = evaluation.split_masks(ds, split, SPLIT_SEED)
        t0 = time.perf_counter()
        model, report = train(ds.X[tr], ds.y[tr], OUTPUT[task], cfg)
        report["train_time_s"] = time.perf_counter() - t0
        save_model(model, paths[split], {**meta, "split": split})
        doc["splits"][split] = {
            "train": evaluation.metrics(model.predict(ds.X[tr]), ds.y[tr]),
            "test": evaluation.metrics(model.predict(ds.X[te]), ds.y[te]),
            "test_trials": int(np.unique(ds.trial[te]).size),
            "test_mu": sorted({round(float(m), 6) for m in ds.pattern_mu()[te]})
            if split == "trial" else None}
        doc["training"][split] = report
        test_arrays[f"X_{split}"] = ds.X[te]
        test_arrays[f"y_{split}"] = ds.y[te]
        test_arrays[f"mu_{split}"] = ds.pattern_mu()[te]     # the trial of each pattern
        test_arrays[f"seed_{split}"] = ds.pattern_seed()[te]
    np.savez_compressed(paths["testset"], **test_arrays)
    paths["metrics"].write_text(json.dumps(doc, indent=1, allow_nan=False) + "\n")
    return doc


def load_checked(path: Path, task: str, params: dict[str, Any], n_features: int) -> MLP:
    model, meta = load_model(path)
    check_inputs(meta, path, task, feature_params(params), n_features)
    return model


def evaluate_task(task: str, protocol: str = "thesis", directory: Path | None = None,
                  jobs: int | None = None, mu_values: list[float] | None = None,
                  seed: int | None = None, cache: Path | None = None,
                  cached_only: bool = False, params: dict[str, Any] | None = None,
                  ) -> tuple[dict[str, Any], dict[str, tuple]]:
    """Metrics of the saved models; with ``mu_values`` on fresh trials at those mu.

    Returns the JSON document (``mae`` ... ``n`` of the trial split, or of the fresh
    trials, at the top level, with ``per_mu`` of those trials; ``splits`` keyed
    ``pattern`` and ``trial``) and the
    (output, target, metrics) per panel for the plot.
    """
    paths = model_paths(task, protocol, directory)
    params = params or datasets.default_params(task, protocol)
    panels: dict[str, tuple] = {}
    if mu_values is not None:
        fresh = datasets.fresh_params(task, protocol, mu_values, 0 if seed is None else seed)
        ds = datasets.get(fresh, cache, jobs=jobs, regenerate=not cached_only)
        model = load_checked(paths["trial"], task, params, ds.X.shape[1])
        out = model.predict(ds.X)
        m = evaluation.metrics(out, ds.y)
        panels["fresh trials"] = (out, ds.y, m)
        doc = {"task": task, "protocol": protocol, "split": "fresh", **m,
               "mu_values": fresh["mu"]["values"], "seed": fresh["seeds"][0],
               "per_mu": _per_mu(ds, out)}
        return doc, panels
    ds = datasets.get(params, cache, jobs=jobs, regenerate=not cached_only)
    doc = {"task": task, "protocol": protocol, "split": "trial", "splits": {}}
    for split in ("pattern", "trial"):
        model = load_checked(paths[split], task, params, ds.X.shape[1])
        _, te = evaluation.split_masks(ds, split, SPLIT_SEED)
        out = model.predict(ds.X[te])
        m = evaluation.metrics(out, ds.y[te])
        doc["splits"][split] = m
        panels[f"{split} split (test)"] = (out, ds.y[te], m)
        if split == "trial":
            # where the error is: per held-out mu (its held-out seeds' outputs)
            doc["per_mu"] = _per_mu(ds.subset(te), out)
    doc.update(doc["splits"]["trial"])
    doc["thesis_pattern_split"] = THESIS[task]
    return doc, panels


def _per_mu(ds: datasets.Dataset, out: np.ndarray) -> list[dict[str, float]]:
    rows = []
    pm = ds.pattern_mu()
    for mu in np.unique(pm):
        sel = pm == mu
        rows.append({"mu": float(mu), "mean_output": float(np.mean(out[sel])),
                     "mae": float(np.mean(np.abs(out[sel] - ds.y[sel]))), "n": int(sel.sum())})
    return rows


def check_committed(task: str, protocol: str = "thesis", directory: Path | None = None
                    ) -> dict[str, dict[str, float]]:
    """Recompute the committed test metrics from the committed models and test sets."""
    if (task, protocol) == ("friction", "grasp"):
        from dexgrip_ros.estimation import grasp

        return grasp.check_committed(directory)
    paths = model_paths(task, protocol, directory)
    if not paths["metrics"].is_file():
        raise UserError(f"{paths['metrics']}: not found (run dexgrip train {task})")
    doc = json.loads(paths["metrics"].read_text())
    with np.load(paths["testset"], allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    out = {}
    for split in ("trial", "pattern"):
        model, _ = load_model(paths[split])
        out[split] = evaluation.metrics(model.predict(arrays[f"X_{split}"]),
                                        arrays[f"y_{split}"])
        out[split]["committed"] = doc["splits"][split]["test"]
    return out
