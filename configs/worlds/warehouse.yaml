# The warehouse (paper Fig. 3, right; modelled on the AWS small warehouse). Six shelves
# 0.88 x 3.9 m (long axis north-south) at 1.85 m pitch: aisles 0.97 m wide. Shelf i centre
# x = 1.85 (i - 1), y from 0 to 3.9. Open floor to the south (y in [-4, 0]); a 1.3 m passage
# between the shelves' north ends (y = 3.9) and the north wall (y = 5.2); a narrow 0.85 m
# passage west of shelf 1 (x in [-1.29, -0.44]); 1.31 m east of shelf 6.
# MO regions: A, B, C at the south ends of aisles 1-2, 2-3, 3-4; D at the north end of the west
# passage; E at the north end of aisle 3-4, in its mouth, so that it also closes the north
# passage at that point (paper Fig. 3: E sits above the shelf ends). Goal area G inside aisle 2-3.
# REP-103 map frame: x east, y north, metres.
name: warehouse
description: six shelves, five aisles, MO regions A-E, goal G in aisle 2-3
resolution: 0.05
bounds: {x_min: -1.6, x_max: 11.3, y_min: -4.3, y_max: 5.5}
boxes:
  - {name: wall_s, kind: wall, x: 4.855, y: -4.1, sx: 12.69, sy: 0.2, sz: 2.5}
  - {name: wall_n, kind: wall, x: 4.855, y: 5.3, sx: 12.69, sy: 0.2, sz: 2.5}
  - {name: wall_w, kind: wall, x: -1.39, y: 0.6, sx: 0.2, sy: 9.6, sz: 2.5}
  - {name: wall_e, kind: wall, x: 11.1, y: 0.6, sx: 0.2, sy: 9.6, sz: 2.5}
  - {name: shelf_1, kind: shelf, x: 0.0, y: 1.95, sx: 0.88, sy: 3.9, sz: 2.0}
  - {name: shelf_2, kind: shelf, x: 1.85, y: 1.95, sx: 0.88, sy: 3.9, sz: 2.0}
  - {name: shelf_3, kind: shelf, x: 3.7, y: 1.95, sx: 0.88, sy: 3.9, sz: 2.0}
  - {name: shelf_4, kind: shelf, x: 5.55, y: 1.95, sx: 0.88, sy: 3.9, sz: 2.0}
  - {name: shelf_5, kind: shelf, x: 7.4, y: 1.95, sx: 0.88, sy: 3.9, sz: 2.0}
  - {name: shelf_6, kind: shelf, x: 9.25, y: 1.95, sx: 0.88, sy: 3.9, sz: 2.0}
regions:
  - {name: A, x: 0.925, y: 0.35, yaw: 0.0}
  - {name: B, x: 2.775, y: 0.35, yaw: 0.0}
  - {name: C, x: 4.625, y: 0.35, yaw: 0.0}
  - {name: D, x: -0.865, y: 3.55, yaw: 0.0}
  - {name: E, x: 4.625, y: 4.45, yaw: 0.0}  # in the mouth of aisle 3-4, closing the north passage there too
  - {name: CARRY, x: 3.0, y: -2.0, yaw: 0.0}  # namo-bench collect --drives loaded: an MO to carry on the open floor
areas:
  - {name: south, x_min: -0.5, x_max: 6.0, y_min: -3.3, y_max: -1.0}
  - {name: G, x_min: 2.70, x_max: 2.85, y_min: 1.6, y_max: 2.6}
  - {name: carry, x_min: 2.26, x_max: 2.31, y_min: -2.03, y_max: -1.97}  # facing CARRY, within load reach
