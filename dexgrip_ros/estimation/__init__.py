"""Friction and incipient-slip estimators (thesis §4.5, §5.2, §5.3), no ROS.

- :mod:`.datasets`: trials simulated by the simulator and afferent cores, cached.
- :mod:`.models`: the thesis's MLP (one hidden layer of 3 tanh units) in PyTorch,
  with its input normalisation, saved as tensors only.
- :mod:`.training`: seeded full-batch L-BFGS; :mod:`.evaluation`: splits, metrics, plots.
"""
