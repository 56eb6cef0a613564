"""The world part of the simulator: PyBullet bodies from a :class:`namo_bt.world.World` and a
:class:`Mission`, in the map frame (REP-103: x, y on the floor, z up; the floor's top is z = 0).

Static boxes (walls, shelves, furniture) are mass-0 bodies standing on a floor box whose top
is z = 0: a ``GEOM_BOX`` visual each, and together one static triangle-mesh collision body
with exactly their geometry. MOs are dynamic cubes: ``GEOM_BOX`` collision, textured OBJ visual
(``sim/assets/mo_cube.obj``) carrying the MO's ArUco marker on all six faces.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from namo_bt.world import Mission, MoTruth, World

from .assets_gen import MO_OBJ, marker_texture
from .physics import GRAVITY, MO_GROUP

COLOURS = {"wall": [0.75, 0.75, 0.72, 1], "shelf": [0.9, 0.75, 0.15, 1], "furniture": [0.55, 0.4, 0.25, 1]}
MO_FRICTION = 0.8
FLOOR_FRICTION = 1.0


@dataclass
class MoBody:
    """One MO in PyBullet: its hidden truth (pose drawn, success rate), body id, edge [m],
    mass [kg]."""

    truth: MoTruth
    body: int
    size: float
    mass: float


@dataclass
class Scene:
    """The bodies of a built world: the floor, the static collision body, the MOs by marker id."""

    floor: int
    static: dict  # body id -> box name
    mos: dict  # marker id -> MoBody

    def mo_pose(self, pb: Any, marker_id: int) -> tuple[float, float, float, float]:
        """True ``(x [m], y [m], z [m], yaw [rad])`` of an MO's centre in map."""
        pos, orn = pb.getBasePositionAndOrientation(self.mos[marker_id].body)
        return pos[0], pos[1], pos[2], pb.getEulerFromQuaternion(orn)[2]

    def apply_weights(self, pb: Any, carried: int | None) -> None:
        """Before a physics tick: push every MO on the floor down with its weight (PyBullet's
        gravity is zero, see :mod:`sim.physics`); a carried MO hangs on its constraint."""
        for mid, mo in self.mos.items():
            if mid != carried:
                pos, _ = pb.getBasePositionAndOrientation(mo.body)
                pb.applyExternalForce(mo.body, -1, [0, 0, -mo.mass * GRAVITY], pos, pb.WORLD_FRAME)


def build(pb: Any, world: World, mission: Mission, floor_visual: bool = False) -> Scene:
    """Create floor, static boxes and MOs in the (freshly reset) client ``pb``.

    The floor has no visual shape unless ``floor_visual`` (GUI): the software renderer's cost
    is mostly the floor's fill, and the camera needs only MOs and what occludes them."""
    b = world.bounds
    hx, hy = (b.x_max - b.x_min) / 2 + 1.0, (b.y_max - b.y_min) / 2 + 1.0
    cx, cy = (b.x_max + b.x_min) / 2, (b.y_max + b.y_min) / 2
    floor = pb.createMultiBody(
        0,
        pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[hx, hy, 0.05]),
        pb.createVisualShape(pb.GEOM_BOX, halfExtents=[hx, hy, 0.05], rgbaColor=[0.62, 0.6, 0.56, 1])
        if floor_visual else -1,
        [cx, cy, -0.05],
    )
    pb.changeDynamics(floor, -1, lateralFriction=FLOOR_FRICTION)
    static = {}
    for box in world.boxes:  # visuals: one box each
        he = [box.sx / 2, box.sy / 2, box.sz / 2]
        pb.createMultiBody(0, -1, pb.createVisualShape(pb.GEOM_BOX, halfExtents=he, rgbaColor=COLOURS[box.kind]),
                           [box.x, box.y, box.sz / 2], pb.getQuaternionFromEuler([0, 0, box.yaw]))
    # collision: every static box in ONE static triangle mesh (same geometry); a ray test
    # against a BVH mesh costs half of one against many box shapes, and the lidar is the
    # biggest cost of a simulated second after the camera
    verts, idx = static_mesh(world)
    body = pb.createMultiBody(0, pb.createCollisionShape(pb.GEOM_MESH, vertices=verts, indices=idx,
                                                          flags=pb.GEOM_FORCE_CONCAVE_TRIMESH), -1, [0, 0, 0])
    pb.changeDynamics(body, -1, lateralFriction=0.5)
    static[body] = "static"
    mos = {}
    for m in mission.mos:
        body = spawn_mo(pb, m)
        mos[m.marker_id] = MoBody(m, body, m.size, m.mass)
    return Scene(floor, static, mos)


_BOX_FACES = [(0, 2, 1), (0, 3, 2), (4, 5, 6), (4, 6, 7), (0, 1, 5), (0, 5, 4),
              (1, 2, 6), (1, 6, 5), (2, 3, 7), (2, 7, 6), (3, 0, 4), (3, 4, 7)]


def static_mesh(world: World) -> tuple[list, list]:
    """Vertices and triangle indices of all static boxes (outward-facing triangles)."""
    verts: list = []
    idx: list = []
    for b in world.boxes:
        base = len(verts)
        c = b.corners()  # counter-clockwise seen from above
        for z in (0.0, b.sz):
            verts.extend([float(p[0]), float(p[1]), float(z)] for p in c)
        for f in _BOX_FACES:
            idx.extend(base + i for i in f)
    return verts, idx


def spawn_mo(pb: Any, m: MoTruth) -> int:
    """Create MO ``m`` standing on the floor at its drawn pose; returns the body id."""
    s = m.size
    vis = pb.createVisualShape(pb.GEOM_MESH, fileName=str(MO_OBJ), meshScale=[s, s, s])
    col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[s / 2] * 3)
    body = pb.createMultiBody(m.mass, col, vis, [m.x, m.y, s / 2 + 1e-4],
                              pb.getQuaternionFromEuler([0, 0, m.yaw]))
    tex = pb.loadTexture(str(marker_texture(m.marker_id)))
    pb.changeVisualShape(body, -1, textureUniqueId=tex, rgbaColor=[1, 1, 1, 1])
    pb.changeDynamics(body, -1, lateralFriction=MO_FRICTION, spinningFriction=0.02,
                      rollingFriction=0.0, linearDamping=0.1, angularDamping=0.1)
    pb.setCollisionFilterGroupMask(body, -1, MO_GROUP, -1)  # see sim.physics.RAY_GROUP
    return body
