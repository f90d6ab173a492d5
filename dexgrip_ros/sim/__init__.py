"""Simulator core: PyBullet rigid-body world plus a taxel skin contact model.

Plain Python, no ROS imports. Materials, object specs and the grip command are
shared vocabulary in :mod:`dexgrip_ros.core`. Modules:

- :mod:`skin`      fingertip contact mechanics (MDR + flattening) on a taxel grid
- :mod:`kernels`   the compiled (numba) stages of a step: the skin of both digits,
                   the world's contact geometry, torsion, wrench split, actuators
- :mod:`world`     :class:`GripperWorld`: arm, two force-controlled digits,
                   table, object; ``step(GripCommand) -> StepResult``
- :mod:`lift`      a lift run in the world with the scripted profile, recorded
- :mod:`experiments` press / slip-ramp / same-ratio experiments and plots
- :mod:`bench`     real-time-factor benchmark
- :mod:`cli`       argparse registration for ``dexgrip experiment|bench``
"""
