"""namo_bt.behaviours: the py_trees leaves that the mission trees in ``trees/*.xml`` name.

One leaf per file, as Nav2 keeps its behaviour-tree nodes: navigation (``plan_path``,
``follow_path``, ``at_goal``), the blockage and its decision (``detect_mos``, ``estimate_options``,
``decide``, ``is_removal``, ``mark_bypassed``, ``reveal_truth``), the removal (``plan_removal``,
``approach_mo``, ``load_mo``, and the carry subtree ``back_out``, ``take_stock``,
``nudge_for_turn``, ``carry_to_stand``, then ``unload_mo``) and LaMB's (``lamb_plan``,
``follow_lattice``). Beside them: ``base`` (the leaves' bases: a mission leaf, a drive, a
robot action), ``loaded`` (what the carry's drives share), ``btcpp`` (BehaviorTree.CPP's control
nodes with its semantics, and the one node-kind table), ``context`` (the resources leaves share:
the link, the configs) and ``registry`` (XML tag → class, for the tree loader).
"""
