"""The NAMOUnc uncertainty models and the decision: pure functions on numbers and arrays.

No I/O, no py_trees, no zenoh. Import the submodules: ``observation``, ``bypass``,
``removal``, ``blockage``, ``decision`` and ``interval``.
Equation numbers in docstrings are those of the paper's numbered displays (eq. 1 = Σ_MO, ...,
eq. 13 = the Laplace utility).
"""
