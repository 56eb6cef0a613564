# The room (paper Fig. 3, left): the robot starts in the open west part; the only way to the
# goal G runs north, east along a 0.9 m corridor over the central block, and south down a 0.9 m
# corridor. One MO at the entrance of the north corridor blocks it (0.45 m cube: gaps of ~0.23 m each side,
# less than the robot's 0.6 m diameter). REP-103 map frame: x east, y north, metres.
name: room
description: one corridor around a central block, blocked by one MO
resolution: 0.05
bounds: {x_min: -0.3, x_max: 5.2, y_min: -0.3, y_max: 4.3}
boxes:
  - {name: wall_s, kind: wall, x: 2.45, y: -0.1, sx: 5.3, sy: 0.2, sz: 1.0}
  - {name: wall_n, kind: wall, x: 2.45, y: 4.1, sx: 5.3, sy: 0.2, sz: 1.0}
  - {name: wall_w, kind: wall, x: -0.1, y: 2.0, sx: 0.2, sy: 4.0, sz: 1.0}
  - {name: wall_e, kind: wall, x: 5.0, y: 2.0, sx: 0.2, sy: 4.0, sz: 1.0}
  - {name: block, kind: wall, x: 3.1, y: 1.55, sx: 1.8, sy: 3.1, sz: 1.0}
regions:
  - {name: MO, x: 2.5, y: 3.55, yaw: 0.0}  # at the corridor entrance, seen from the open west part (paper Fig. 3)
areas:
  - {name: start, x_min: 0.5, x_max: 1.7, y_min: 0.5, y_max: 2.2}
  - {name: G, x_min: 4.35, x_max: 4.55, y_min: 0.5, y_max: 1.2}
