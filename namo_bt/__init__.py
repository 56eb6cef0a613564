"""namo-bt: a behaviour-tree mission executive for navigation among movable obstacles.

Kept light on purpose: the robot process imports ``namo_bt.transport.protocol`` and ``namo_bt.config``
without pulling in py_trees, zenoh or the planner.
"""

__version__ = "0.1.0"
