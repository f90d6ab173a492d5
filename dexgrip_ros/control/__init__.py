"""Controllers of the hand (no ROS).

- :mod:`scripted` the open-loop scripted lift: a fixed-force profile that is told
                  the object's weight and friction (the oracle baseline)
- :mod:`events`   events of a recorded lift from the simulated state, for scoring
"""
