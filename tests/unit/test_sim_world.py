"""World and scenario files, the per-seed mission draw, the static map, and that the map and
the PyBullet world agree (lidar in PyBullet vs ray march on the rasterised map)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from namo_bt.config import ConfigError, load_robot_config
from namo_bt.world import (
    draw_mission,
    list_scenarios,
    load_scenario,
    load_world,
    rasterise,
    write_world_map,
)
from namo_bt.planning.grid import load_map

REQUIRED = ["room", "warehouse-ABC", "warehouse-AB", "warehouse-BC", "warehouse-ABE", "warehouse-ABD",
            "warehouse-BCE"]


def test_required_scenarios_load_and_draw():
    names = list_scenarios()
    for n in REQUIRED + ["warehouse-AB-sr0.2", "warehouse-AB-sr0.9", "warehouse-ABC-sr0.2",
                         "warehouse-BC-sr0.9", "warehouse-ABC-est0.9-sr0.2"]:
        assert n in names
        sc = load_scenario(n)
        assert sc.name == n and sc.time_limit == 300.0
        m = draw_mission(sc, 0)
        w = load_world(sc.world)
        area = w.area(sc.start.area)
        assert area.x_min <= m.start[0] <= area.x_max and area.y_min <= m.start[1] <= area.y_max
        g = w.area(sc.goal.area)
        assert g.x_min <= m.goal[0] <= g.x_max and g.y_min <= m.goal[1] <= g.y_max


def test_scenario_regions_and_sr_variants():
    abc = load_scenario("warehouse-ABC")
    assert [m.region for m in abc.mos] == ["A", "B", "C"]
    assert [m.marker_id for m in abc.mos] == [1, 2, 3]
    assert sorted(m.region for m in load_scenario("warehouse-ABE").mos) == ["A", "B", "E"]
    assert sorted(m.region for m in load_scenario("warehouse-ABD").mos) == ["A", "B", "D"]
    assert sorted(m.region for m in load_scenario("warehouse-BCE").mos) == ["B", "C", "E"]
    lo = load_scenario("warehouse-AB-sr0.2")
    assert [m.success_rate for m in lo.mos] == [0.2, 0.2]
    assert (lo.prior.alpha, lo.prior.beta) == (2.0, 8.0)
    hi = load_scenario("warehouse-ABC-sr0.9")
    assert [m.success_rate for m in hi.mos] == [0.9] * 3
    biased = load_scenario("warehouse-ABC-est0.9-sr0.2")
    assert (biased.prior.alpha, biased.prior.beta) == (9.0, 1.0)
    assert [m.success_rate for m in biased.mos] == [0.2] * 3
    room = load_scenario("room")
    assert len(room.mos) == 1


def test_mission_draw_is_deterministic_and_seed_dependent():
    a, b = draw_mission("warehouse-ABC", 11), draw_mission("warehouse-ABC", 11)
    assert a == b
    c = draw_mission("warehouse-ABC", 12)
    assert c.start != a.start and c.goal != a.goal
    # MO jitter stays within the stated bounds around the region centre
    w = load_world("warehouse")
    for seed in range(20):
        m = draw_mission("warehouse-ABC", seed)
        for mo in m.mos:
            r = w.region(mo.region)
            assert abs(mo.x - r.x) <= 0.05 + 1e-12 and abs(mo.y - r.y) <= 0.05 + 1e-12
        # the start keeps its clearance from boxes and MOs
        assert w.clearance(np.array([m.start[:2]]))[0] >= 0.45


def test_warehouse_geometry_matches_the_design():
    w = load_world("warehouse")
    shelves = sorted((b for b in w.boxes if b.kind == "shelf"), key=lambda b: b.x)
    assert len(shelves) == 6
    for s in shelves:
        assert s.sx == pytest.approx(0.88) and s.sy == pytest.approx(3.9)
    pitch = np.diff([s.x for s in shelves])
    assert np.allclose(pitch, 1.85)
    assert np.allclose(pitch - 0.88, 0.97)  # aisles about 1 m
    # G inside aisle 2-3, A/B/C at the south ends of aisles 1-2, 2-3, 3-4
    g = w.area("G")
    assert shelves[1].x + 0.44 < g.x_min and g.x_max < shelves[2].x - 0.44
    for name, (i, j) in {"A": (0, 1), "B": (1, 2), "C": (2, 3)}.items():
        r = w.region(name)
        assert shelves[i].x < r.x < shelves[j].x and r.y < 1.0
    assert w.region("E").y > 3.0 and shelves[2].x < w.region("E").x < shelves[3].x
    assert w.region("D").x < shelves[0].x - 0.44 and w.region("D").y > 3.0


def test_map_rasterisation_and_map_server_files(tmp_path):
    om = rasterise("warehouse")
    w = load_world("warehouse")
    assert om.resolution == w.resolution
    assert om.origin == (w.bounds.x_min, w.bounds.y_min)
    # inside a shelf: occupied; in an aisle: free; row 0 is the south edge
    assert om.is_occupied([[1.85, 2.0]])[0] and not om.is_occupied([[2.775, 2.0]])[0]
    assert om.is_occupied([[4.0, -4.1]])[0] and not om.is_occupied([[4.0, -3.0]])[0]
    (row,), (col,) = om.world_to_cell([[w.bounds.x_min + 0.01, w.bounds.y_min + 0.01]])
    assert (row, col) == (0, 0)  # (rows, cols): row 0 is the south edge, column 0 the west
    img, meta = write_world_map(w, tmp_path / "warehouse")
    y = yaml.safe_load(meta.read_text())
    assert y["image"] == "warehouse.pgm" and y["resolution"] == 0.05
    assert y["origin"] == [w.bounds.x_min, w.bounds.y_min, 0.0]
    assert y["negate"] == 0 and y["occupied_thresh"] == 0.65 and y["free_thresh"] == 0.196
    raw = img.read_bytes()
    assert raw.startswith(f"P5\n{om.shape[1]} {om.shape[0]}\n255\n".encode())
    back = load_map(meta)
    assert np.array_equal(back.occupied, om.occupied)
    # the image's first row is the north edge (map_server convention)
    pixels = np.frombuffer(raw[-om.shape[0] * om.shape[1]:], np.uint8).reshape(om.shape)
    assert np.array_equal(pixels[::-1] == 0, om.occupied)
    png, _ = write_world_map(w, tmp_path / "warehouse_png", "png")
    assert png.read_bytes().startswith(b"\x89PNG")


def _ray_march(grid, x: float, y: float, angle: float, range_max: float) -> float:
    """Distance along a ray to the first occupied cell of ``grid`` (``inf`` if none within
    ``range_max``), in steps of a quarter cell."""
    step = grid.resolution / 4
    d = np.arange(0.0, range_max + step, step)
    hit = np.flatnonzero(grid.is_occupied(np.stack([x + d * math.cos(angle), y + d * math.sin(angle)], axis=1)))
    return float(d[hit[0]]) if len(hit) else math.inf


@pytest.mark.parametrize("world", ["room", "warehouse"])
def test_pybullet_world_agrees_with_the_map(world):
    """Lidar ranges in PyBullet (MOs removed) vs a ray march on the generated map."""
    from namo_sim.engine import Simulator

    cfg = load_robot_config()
    om = rasterise(world)
    sim = Simulator(cfg)
    try:
        sc = load_scenario("room" if world == "room" else "warehouse-ABC")
        from dataclasses import replace

        sim.reset(replace(sc, mos=[]), 0)
        rng = np.random.default_rng(0)
        errors = []
        for seed in range(4):
            m = draw_mission(sc, seed)
            x, y, th = m.start
            sim.pb.resetBasePositionAndOrientation(sim.base.body, [x, y, 0.0], sim.pb.getQuaternionFromEuler([0, 0, th]))
            lidar = sim.sensing.lidar
            r = lidar.scan(sim.pb, rng, sim.base.body)
            ang = lidar.angle_min + lidar.angle_increment * np.arange(len(r)) + th
            for i in range(0, len(r), 15):
                expect = _ray_march(om, x, y, float(ang[i]), cfg.lidar.range_max)
                if math.isinf(expect) or math.isinf(r[i]):
                    assert math.isinf(expect) == math.isinf(r[i]) or abs(min(expect, r[i]) - cfg.lidar.range_max) < 0.2
                    continue
                errors.append(r[i] - expect)
        errors = np.abs(errors)
        # cell-centre rasterisation: a wall face lies within one cell diagonal of the map's edge
        assert len(errors) > 50
        assert errors.max() < om.resolution * math.sqrt(2) + 4 * sim.truth.lidar.sigma
        assert np.median(errors) < om.resolution
    finally:
        sim.close()


def test_rays_pass_through_the_robot_and_hit_an_mo_behind_it():
    """The robot is invisible to ray tests (its mask lacks the rays' group, sim.physics), so a
    ray through it reaches the MO beyond it: the MO is still seen."""
    from namo_sim.engine import Simulator

    sim = Simulator(load_robot_config())
    try:
        sim.reset("warehouse-ABC", 0)
        pb = sim.pb
        _, mo = sorted(sim.scene.mos.items())[0]
        sx, sy, _ = sim.mission.start  # on the open floor south of the shelves
        pb.resetBasePositionAndOrientation(mo.body, [sx + 1.0, sy, mo.size / 2], [0, 0, 0, 1])
        pb.resetBasePositionAndOrientation(sim.base.body, [sx, sy, sim.base.com_z], [0, 0, 0, 1])
        pb.stepSimulation()
        hit = pb.rayTest([sx - 0.8, sy, 0.2], [sx + 1.5, sy, 0.2])[0]  # through the robot
        assert hit[0] == mo.body
        assert hit[3][0] == pytest.approx(sx + 1.0 - mo.size / 2, abs=1e-3)
    finally:
        sim.close()


# ------------------------------------------------------------------- bad files


def _write(tmp_path, name, data):
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data) if not isinstance(data, str) else data)
    return p


GOOD = {"name": "t", "world": "room", "start": {"area": "start"}, "goal": {"area": "G"},
        "mos": [{"region": "MO", "marker_id": 7}]}


@pytest.mark.parametrize("patch, field, value", [
    ({"time_limit": -5}, "time_limit", -5),
    ({"speed": 3}, "speed", 3),
    ({"mos": [{"region": "MO", "marker_id": 99}]}, "mos[0].marker_id", 99),
    ({"mos": [{"region": "MO", "marker_id": 7, "success_rate": 1.5}]}, "mos[0].success_rate", 1.5),
    ({"mos": [{"region": "Z", "marker_id": 7}]}, "mos[0].region", "Z"),
    ({"mos": [{"region": "MO", "marker_id": 7}, {"region": "MO", "marker_id": 7}]}, "mos[1].marker_id", 7),
    ({"start": {"area": "nowhere"}}, "start.area", "nowhere"),
    ({"prior": {"alpha": 0, "beta": 1}}, "prior.alpha", 0),
    ({"mos": [{"region": "MO", "marker_id": 7, "size": "big"}]}, "mos[0].size", "big"),
    ({"world": "atlantis"}, "world", "atlantis"),
])
def test_bad_scenario_names_file_field_and_value(tmp_path, patch, field, value):
    p = _write(tmp_path, "bad.yaml", {**GOOD, **patch})
    with pytest.raises(ConfigError) as exc:
        load_scenario(p)
    assert exc.value.field == field
    assert exc.value.value == value
    assert str(p) in str(exc.value) and field in str(exc.value)


def test_scenario_extends_and_all_mos(tmp_path):
    p = _write(tmp_path, "child.yaml", {"extends": "warehouse-AB", "name": "child", "all_mos": {"mass": 12.0}})
    sc = load_scenario(p)
    assert sc.name == "child" and [m.mass for m in sc.mos] == [12.0, 12.0]
    bad = _write(tmp_path, "child2.yaml", {"extends": "warehouse-AB", "all_mos": {"success_rate": 2}})
    with pytest.raises(ConfigError) as exc:
        load_scenario(bad)
    assert exc.value.field == "mos[0].success_rate" and str(bad) in str(exc.value)
    loop = _write(tmp_path, "loop.yaml", {"extends": str(tmp_path / "loop.yaml")})
    with pytest.raises(ConfigError) as exc:
        load_scenario(loop)
    assert exc.value.field == "extends"


def test_world_file_next_to_the_scenario(tmp_path):
    w = yaml.safe_load(open(load_world("room").source))
    w["name"] = "my-room"
    _write(tmp_path, "my-room.yaml", w)
    p = _write(tmp_path, "s.yaml", {**GOOD, "world": "my-room.yaml"})
    sc = load_scenario(p)
    assert load_world(sc.world).name == "my-room"
    assert draw_mission(sc, 0).world == "my-room"


def test_bad_world_names_field(tmp_path):
    w = yaml.safe_load(open(load_world("room").source))
    w["boxes"][0]["sx"] = -1
    p = _write(tmp_path, "w.yaml", w)
    with pytest.raises(ConfigError) as exc:
        load_world(p)
    assert exc.value.field == "boxes[0].sx" and exc.value.value == -1
    w = yaml.safe_load(open(load_world("room").source))
    w["bounds"]["x_min"] = 100
    p = _write(tmp_path, "w2.yaml", w)
    with pytest.raises(ConfigError) as exc:
        load_world(p)
    assert exc.value.field == "bounds.x_min"
    p = _write(tmp_path, "w3.yaml", "name: [unclosed")
    with pytest.raises(ConfigError):
        load_world(p)
    w = yaml.safe_load(open(load_world("room").source))
    w["boxes"][1]["kind"] = "lava"
    with pytest.raises(ConfigError) as exc:
        load_world(_write(tmp_path, "w4.yaml", w))
    assert exc.value.field == "boxes[1].kind"
