"""namo_bt.planning: occupancy grid and the planning side of NAMOUnc (design section 4).

Modules (import them directly; this package imports nothing, to stay light):

- ``grid``: :class:`~namo_bt.planning.grid.OccupancyGrid`, map_server I/O, exact inflation,
  MO belief regions (Minkowski-dilated ellipses), ``planning_grid``;
- ``collision``: the cells a segment crosses, whether segments and polylines are free;
- ``paths``: MCP_Geometric shortest paths, line-of-sight shortcutting, fixed-spacing poses;
- ``routes``: routes from anywhere to one goal from one search, and read off the static map's;
- ``widths``: passage widths by perpendicular ray casting;
- ``explored``: the camera's explored map;
- ``stock``: stock-region search;
- ``lamb_lattice``, ``lamb``: strategy ``lamb`` (LaMB, Muguira-Iturralde et al. 2023): the
  (x, y, θ) lattice with its camera model, and the visibility-constrained, relaxed, tourist and
  through-the-MOs searches;
- (the removal plan and T_MO live in ``namo_bt.pricing.removal_plan`` and ``pricing/costs.py``)
"""
