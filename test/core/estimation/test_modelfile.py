"""The run time reads model files without torch: the same arrays, the same refusals."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from dexgrip_ros.estimation.modelfile import ModelFileError, read_weights

MODELS = sorted((Path(__file__).resolve().parents[3] / "models").glob("*.pt"))


@pytest.mark.parametrize("path", MODELS, ids=lambda p: p.name)
def test_weights_are_torchs_tensors_bit_for_bit(path):
    w, meta = read_weights(path)
    blob = torch.load(path, map_location="cpu", weights_only=True)
    assert meta["output"] == w.output and meta["n_inputs"] == w.n_inputs
    for k, t in blob["tensors"].items():
        want = t.numpy()
        assert w.tensors[k].dtype == want.dtype and np.array_equal(w.tensors[k], want), k
        assert not w.tensors[k].flags.writeable


class _Evil:
    def __reduce__(self):
        return (os.system, ("touch /tmp/dexgrip-evil-weights-ran",))


def test_code_in_the_pickle_is_refused_without_running(tmp_path):
    marker = Path("/tmp/dexgrip-evil-weights-ran")
    marker.unlink(missing_ok=True)
    path = tmp_path / "evil.pt"
    torch.save({"format": "dexgrip-mlp-v1", "tensors": {"w1": torch.zeros(2)},
                "payload": _Evil()}, path)
    with pytest.raises(ModelFileError, match="refused, it carries code.*posix.system"):
        read_weights(path)
    assert not marker.exists()


def test_the_estimators_run_time_never_imports_torch():
    code = ("import sys\n"
            "from dexgrip_ros.estimation.online import OnlineEstimators\n"
            "from dexgrip_ros.control.closedloop import run_lift\n"
            "import dexgrip_ros.estimator_node\n"
            "OnlineEstimators()\n"
            "assert 'torch' not in sys.modules, 'torch imported'\n")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 0, res.stderr[-2000:]
