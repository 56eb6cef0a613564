"""The NAMOUnc uncertainty models and the decision: pure functions on numbers and arrays.

No I/O, no py_trees, no zenoh. Import the submodules: ``observation``, ``bypass``,
``removal``, ``blockage``, ``decision`` and ``interval``.
"""
