"""The node graph as a whole: benchmarks of the lockstep lift, composed and as processes.

The plumbing itself lives next to the nodes (``dexgrip_ros.compose``,
``dexgrip_ros.lockstep``, ``dexgrip_ros.nodeutil``); this part measures it.
"""
