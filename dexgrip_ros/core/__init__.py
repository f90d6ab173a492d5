"""The vocabulary every part of dexgrip shares: plain Python, no ROS, no PyBullet.

- :mod:`constants` the digits and gravity
- :mod:`command`   :class:`GripCommand`, what a controller asks of the hand, and
                   the hand's force and speed limits
- :mod:`materials` the material catalogue (skin friction, density)
- :mod:`objects`   object specifications (size, mass, material, taper, COM) and
                   the standard test object's defaults
- :mod:`sensing`   what the hand's sensors report: taxel blocks, afferent unit
                   tables, wrenches, poses, the vision percept
- :mod:`truth`     the simulator's ground truth (contact/slip flags, true forces,
                   object pose and friction), for recording and scoring only

The simulator, the controllers, the estimators and the nodes import these
names from here, so none of them needs the PyBullet world to name a command.
"""
