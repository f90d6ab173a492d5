"""Model files are tensors only: round trip, refusals with one-line errors."""

import os
import pickle

import numpy as np
import pytest
import torch

from dexgrip_ros.estimation.models import (
    MLP,
    ModelFileError,
    check_inputs,
    load_model,
    save_model,
)
from dexgrip_ros.estimation.training import TrainConfig, train


def _model(n=5, output="linear"):
    torch.manual_seed(0)
    return MLP(n, 3, output, np.arange(n, dtype=float), np.full(n, 2.0))


def test_round_trip(tmp_path):
    m = _model(output="logistic")
    path = save_model(m, tmp_path / "m.pt", {"task": "slip", "features": {"a": 1}})
    m2, meta = load_model(path)
    X = np.random.default_rng(0).normal(size=(7, 5))
    np.testing.assert_array_equal(m.predict(X), m2.predict(X))
    assert meta["n_inputs"] == 5 and meta["output"] == "logistic" and meta["task"] == "slip"
    check_inputs(meta, path, "slip", {"a": 1}, 5)
    with pytest.raises(ModelFileError, match="expects 5 inputs"):
        check_inputs(meta, path, "slip", {"a": 1}, 38)
    with pytest.raises(ModelFileError, match="other input features"):
        check_inputs(meta, path, "slip", {"a": 2}, 5)
    with pytest.raises(ModelFileError, match="a slip model"):
        check_inputs(meta, path, "friction", {"a": 1}, 5)


class _Evil:
    def __reduce__(self):
        return (os.system, ("touch /tmp/dexgrip-evil-pickle-ran",))


def test_pickle_carrying_code_is_refused(tmp_path):
    marker = "/tmp/dexgrip-evil-pickle-ran"
    if os.path.exists(marker):
        os.remove(marker)
    path = tmp_path / "evil.pt"
    torch.save({"format": "dexgrip-mlp-v1", "payload": _Evil()}, path)
    with pytest.raises(ModelFileError, match="refused, it carries code.*posix.system"):
        load_model(path)
    assert not os.path.exists(marker)
    raw = tmp_path / "raw.pt"
    raw.write_bytes(pickle.dumps(_Evil()))
    with pytest.raises(ModelFileError):
        load_model(raw)
    assert not os.path.exists(marker)


def test_corrupt_missing_and_malformed(tmp_path):
    with pytest.raises(ModelFileError, match="not found"):
        load_model(tmp_path / "none.pt")
    path = save_model(_model(), tmp_path / "m.pt", {"task": "friction"})
    data = path.read_bytes()
    (tmp_path / "cut.pt").write_bytes(data[: len(data) // 2])
    with pytest.raises(ModelFileError, match="corrupt"):
        load_model(tmp_path / "cut.pt")
    blob = torch.load(path, weights_only=True)
    blob["tensors"]["w1"] = torch.zeros(3, 4, dtype=torch.float64)
    torch.save(blob, tmp_path / "shape.pt")
    with pytest.raises(ModelFileError, match="w1"):
        load_model(tmp_path / "shape.pt")
    blob = torch.load(path, weights_only=True)
    blob["tensors"]["x_std"] = torch.zeros(5, dtype=torch.float64)
    torch.save(blob, tmp_path / "norm.pt")
    with pytest.raises(ModelFileError, match="x_std"):
        load_model(tmp_path / "norm.pt")
    torch.save({"format": "something-else"}, tmp_path / "other.pt")
    with pytest.raises(ModelFileError, match="not a dexgrip-mlp-v1"):
        load_model(tmp_path / "other.pt")


def test_lbfgs_fits_a_teacher_network_deterministically():
    rng = np.random.default_rng(1)
    X = rng.normal(3.0, 2.0, size=(200, 6))
    teacher = MLP(6, 3, "logistic", X.mean(0), X.std(0))
    y = teacher.predict(X)
    cfg = TrainConfig(l2=0.0, restarts=1, max_iter=800, seed=3)
    m1, rep = train(X, y, "logistic", cfg)
    m2, _ = train(X, y, "logistic", cfg)
    np.testing.assert_array_equal(m1.predict(X), m2.predict(X))
    assert np.mean(np.abs(m1.predict(X) - y)) < 2e-3
    np.testing.assert_allclose(m1.x_mean.numpy(), X.mean(0))   # normalisation stored
    assert rep["n_train"] == 200
