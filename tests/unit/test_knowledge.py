"""The executive's world model (``namo_bt.knowledge``) on a small fixture grid: MO tracks from
marker detections, the blocking check and the lidar-only trigger, against hand-computed numbers.

No robot process and no Zenoh: detections, poses and scans are built here as the protocol's
dataclasses.

Fixture: a 10 m x 4 m room at 5 cm cells with one-cell walls and a static pillar
x in [6.0, 6.2], y in [1.0, 3.0]. Robot radius 0.3 m, MO diameter 0.45 m: the MO radius is
0.45 / sqrt(2) = 0.3182 m and an MO's 95% region is dilated by 0.6182 m for the blocking check.
"""

import math

import numpy as np
import pytest

from namo_bt.config import (
    BaseConfig,
    CameraConfig,
    EstimatorConfig,
    MoSizeConfig,
    RobotConfig,
    load_estimator_config,
    load_robot_config,
)
from namo_bt.estimators import observation
from namo_bt.knowledge import CARRIED, REMOVED, UNKNOWN_RANGE, Knowledge
from namo_bt.planning.grid import OccupancyGrid
from namo_bt.transport.protocol import Detection, Pose, Scan

RES = 0.05
CHI2_95 = -2.0 * math.log(0.05)
MO_RADIUS = 0.45 / math.sqrt(2.0)
ROBOT_RADIUS = 0.3
MARGIN = MO_RADIUS + ROBOT_RADIUS  # 0.61820


def room() -> OccupancyGrid:
    occ = np.zeros((80, 200), dtype=bool)  # rows: y in [0, 4), cols: x in [0, 10)
    occ[0, :] = occ[-1, :] = True
    occ[:, 0] = occ[:, -1] = True
    occ[20:60, 120:124] = True  # pillar x in [6.0, 6.2), y in [1.0, 3.0)
    return OccupancyGrid(occ, RES, (0.0, 0.0))


def knowledge(mu: float = 0.45) -> Knowledge:
    robot = RobotConfig(base=BaseConfig(radius=ROBOT_RADIUS, inflation_margin=0.08),
                        camera=CameraConfig(horizontal_fov=1.2, range_max=6.0))
    est = EstimatorConfig(confidence=0.95, mo_size=MoSizeConfig(mu=mu, sigma=0.05))
    return Knowledge(room(), robot, est, (7.0, 3.0))


def pose(x, y, theta=0.0, var=(0.0, 0.0, 0.0), stamp=1.0):
    return Pose(stamp, 0, x, y, theta, np.diag(var).tolist())


def det(marker_id, rng, bearing, var=(0.01, 0.0001)):
    return Detection(marker_id, rng, bearing, np.diag(var).tolist())


def scan(ranges, angle_min=0.0, increment=0.01):
    return Scan(0.0, 0, angle_min, increment, 0.1, 10.0, np.asarray(ranges, dtype=float))


def track_at(k: Knowledge, marker_id, x, y, sx=0.1, sy=0.05, stamp=1.0):
    """A track at (x, y) with covariance diag(sx², sy²): seen from 2 m west, heading east."""
    k.observe(pose(x - 2.0, y), [det(marker_id, 2.0, 0.0, (sx**2, (sy / 2.0) ** 2))], stamp)
    t = k.tracks[marker_id]
    np.testing.assert_allclose(t.mean, [x, y], atol=1e-12)
    np.testing.assert_allclose(t.cov, np.diag([sx**2, sy**2]), atol=1e-15)
    return t


def line(x0, y0, x1, y1, n=1001):
    return np.column_stack([np.linspace(x0, x1, n), np.linspace(y0, y1, n)])


# ----------------------------------------------------------------------------- set-up


def test_radii_and_free_area():
    k = knowledge()
    assert k.mo_radius == pytest.approx(MO_RADIUS)
    assert k.robot_radius == ROBOT_RADIUS
    assert k.clearance == pytest.approx(0.38)
    free = 80 * 200 - (2 * 200 + 2 * 78) - 40 * 4
    assert k.free_area == pytest.approx(free * RES**2)
    assert knowledge(mu=0.6).mo_radius == pytest.approx(0.6 / math.sqrt(2.0))


def test_shipped_configs_build_a_knowledge():
    k = Knowledge(room(), load_robot_config(), load_estimator_config(), (7.0, 3.0))
    assert k.mo_radius == pytest.approx(load_estimator_config().mo_size.mu / math.sqrt(2.0))
    assert not k.tracks and not k.unknown.any()


# ------------------------------------------------------------------- tracks and fusion


def test_a_detection_creates_a_track_at_the_observed_position():
    k = knowledge()
    # robot at (1, 2) heading east, marker 7 at 2 m straight ahead: X_MO = (3, 2),
    # Σ_MO = diag(σ_d², d² σ_φ²) = diag(0.01, 4 * 0.0001)
    assert k.observe(pose(1.0, 2.0), [det(7, 2.0, 0.0)], stamp=3.5) == [7]
    t = k.tracks[7]
    assert t.marker_id == 7
    np.testing.assert_allclose(t.mean, [3.0, 2.0], atol=1e-12)
    np.testing.assert_allclose(t.cov, np.diag([0.01, 0.0004]), atol=1e-15)
    assert (t.n_obs, t.last_seen, t.state, t.attempts) == (1, 3.5, "seen", 0)
    assert (t.belief.alpha, t.belief.beta) == (7.0, 3.0)
    # the belief region is the 95% ellipse of that covariance, major axis along x
    e = t.ellipse(0.95)
    assert e.semi_axes == pytest.approx((0.1 * math.sqrt(CHI2_95), 0.02 * math.sqrt(CHI2_95)))
    assert e.angle == pytest.approx(0.0, abs=1e-12)


def test_the_pose_covariance_reaches_the_track():
    k = knowledge()
    # heading variance 0.0025 rad² at 2 m east: 4 * 0.0025 = 0.01 m² across the line of sight
    k.observe(pose(1.0, 2.0, var=(0.0004, 0.0009, 0.0025)), [det(7, 2.0, 0.0, (0.0, 0.0))], 1.0)
    np.testing.assert_allclose(k.tracks[7].cov, np.diag([0.0004, 0.0009 + 0.01]), atol=1e-15)
    # the bearing adds to the heading: 2 m at bearing π/2 from a robot heading east is north
    k.observe(pose(1.0, 1.0), [det(8, 2.0, math.pi / 2)], 1.0)
    np.testing.assert_allclose(k.tracks[8].mean, [1.0, 3.0], atol=1e-12)


def test_a_second_detection_is_fused_by_the_kalman_update():
    k = knowledge()
    k.observe(pose(1.0, 2.0), [det(7, 2.0, 0.0)], stamp=1.0)  # (3, 2), diag(0.01, 0.0004)
    # from (3, 0) heading north, 2.1 m ahead: (3, 2.1), diag(2.1² * 0.0001, 0.01)
    assert k.observe(pose(3.0, 0.0, math.pi / 2), [det(7, 2.1, 0.0)], stamp=2.0) == [7]
    t = k.tracks[7]
    obs_var = np.array([2.1**2 * 0.0001, 0.01])
    prior_var = np.array([0.01, 0.0004])
    gain = prior_var / (prior_var + obs_var)
    # x: both 3; y: 2 + K_y (2.1 - 2)
    np.testing.assert_allclose(t.mean, [3.0, 2.0 + gain[1] * 0.1], atol=1e-12)
    np.testing.assert_allclose(t.cov, np.diag(prior_var * obs_var / (prior_var + obs_var)), atol=1e-15)
    assert t.mean[1] == pytest.approx(2.0 + 0.0004 / 0.0104 * 0.1)
    assert (t.n_obs, t.last_seen) == (2, 2.0)
    # a third one shrinks it further, and the prior counts are not touched by sightings
    k.observe(pose(3.0, 0.0, math.pi / 2), [det(7, 2.1, 0.0)], stamp=3.0)
    assert k.tracks[7].n_obs == 3 and np.all(np.diag(k.tracks[7].cov) < np.diag(t.cov) + 1e-18)
    assert (k.tracks[7].belief.alpha, k.tracks[7].belief.beta) == (7.0, 3.0)


def test_several_markers_in_one_message_make_separate_tracks():
    k = knowledge()
    got = k.observe(pose(1.0, 2.0), [det(3, 2.0, 0.0), det(5, 1.0, math.pi / 2)], 1.0)
    assert got == [3, 5]
    np.testing.assert_allclose(k.tracks[3].mean, [3.0, 2.0], atol=1e-12)
    np.testing.assert_allclose(k.tracks[5].mean, [1.0, 3.0], atol=1e-12)
    assert k.observe(pose(1.0, 2.0), [], 2.0) == []


def test_a_carried_mo_and_stale_sightings_are_not_fused():
    k = knowledge()
    k.observe(pose(1.0, 2.0), [det(7, 2.0, 0.0)], 1.0)
    t = k.tracks[7]
    t.state = CARRIED
    k.observe(pose(1.0, 2.0), [det(7, 3.0, 0.0)], 2.0)
    assert t.n_obs == 1 and t.mean.tolist() == pytest.approx([3.0, 2.0])
    # put down at t = 5: a sighting stamped before (or at) that no longer applies, a later one does
    t.state = REMOVED
    t.moved(5.0)
    k.observe(pose(1.0, 2.0), [det(7, 3.0, 0.0)], 5.0)
    assert t.n_obs == 1
    k.observe(pose(1.0, 2.0), [det(7, 3.0, 0.0)], 5.1)
    assert t.n_obs == 2 and t.mean[0] > 3.0 and t.last_seen == 5.1


def test_learned_beliefs_come_from_the_store():
    class Store:
        def __init__(self):
            self.asked = []

        def belief(self, marker_id, prior):
            self.asked.append((marker_id, prior))
            return (9.0, 1.0) if marker_id == 4 else prior

    k = knowledge()
    k.store = Store()
    k.observe(pose(1.0, 2.0), [det(4, 2.0, 0.0), det(6, 1.0, 0.0)], 1.0)
    assert (k.tracks[4].belief.alpha, k.tracks[4].belief.beta) == (9.0, 1.0)
    assert (k.tracks[6].belief.alpha, k.tracks[6].belief.beta) == (7.0, 3.0)
    assert k.store.asked == [(4, (7.0, 3.0)), (6, (7.0, 3.0))]


# ------------------------------------------------------------------------- blocking


def test_a_path_within_the_dilated_region_is_blocked_one_just_beyond_is_not():
    k = knowledge()
    track_at(k, 7, 5.0, 2.0)  # 95% semi-axes a = 0.1 sqrt(χ²) = 0.2448 (x), b = 0.1224 (y)
    a, b = 0.1 * math.sqrt(CHI2_95), 0.05 * math.sqrt(CHI2_95)
    # a path passing north of the MO at height 2 + d meets the region iff d <= b + MARGIN = 0.7406
    reach_y = b + MARGIN
    assert k.blocking(line(0.5, 2.0 + reach_y - 0.01, 9.5, 2.0 + reach_y - 0.01)) == 7
    assert k.blocking(line(0.5, 2.0 + reach_y + 0.01, 9.5, 2.0 + reach_y + 0.01)) is None
    # along the major axis the reach is a + MARGIN = 0.8630 (the ellipse's orientation matters)
    reach_x = a + MARGIN
    assert k.blocking(line(5.0 + reach_x - 0.01, 0.5, 5.0 + reach_x - 0.01, 3.5)) == 7
    assert k.blocking(line(5.0 + reach_x + 0.01, 0.5, 5.0 + reach_x + 0.01, 3.5)) is None
    # the robot radius and the MO radius both count: without either, a path at d = 0.5 would pass
    assert k.blocking(line(0.5, 2.5, 9.5, 2.5)) == 7
    assert 0.5 > b + MO_RADIUS and 0.5 > b + ROBOT_RADIUS


def test_margin_slack_shrinks_the_dilation():
    k = knowledge()
    track_at(k, 7, 5.0, 2.0)
    b = 0.05 * math.sqrt(CHI2_95)
    d = b + MARGIN - 0.03  # inside by 3 cm
    path = line(0.5, 2.0 + d, 9.5, 2.0 + d)
    assert k.blocking(path) == 7
    assert k.blocking(path, margin_slack=0.02) == 7
    assert k.blocking(path, margin_slack=0.04) is None


def test_a_path_from_inside_a_region_straight_out_of_it_is_not_blocked():
    """The robot beside the MO it has just put down stands within that MO's dilated region."""
    k = knowledge()
    track_at(k, 7, 5.0, 2.0)
    beside = 2.0 + 0.6  # the robot's centre 0.6 m north of the MO: inside the region (0.74)
    assert k.blocking(line(5.0, beside, 5.0, 4.0)) is None  # driving away, north
    assert k.blocking(line(5.0, beside, 8.0, 4.0)) is None  # away, north-east
    # back past the MO: towards it first, so it blocks
    assert k.blocking(line(5.0, beside, 5.0, 0.5)) == 7
    # out, then round and back into the region: blocked where it comes back
    out_and_back = np.vstack([line(5.0, beside, 5.0, 3.5), line(5.0, 3.5, 3.0, 3.5), line(3.0, 3.5, 3.0, 2.0),
                              line(3.0, 2.0, 5.0, 2.0)])
    assert k.blocking(out_and_back) == 7


def test_the_first_mo_along_the_path_is_reported():
    k = knowledge()
    track_at(k, 9, 7.0, 2.0)
    track_at(k, 4, 3.0, 2.0)
    east = line(0.5, 2.0, 9.5, 2.0)
    assert k.blocking(east) == 4
    assert k.blocking(east[::-1]) == 9
    assert k.blocking(east, candidates=[9]) == 9
    assert k.blocking(east, candidates=[]) is None
    assert k.blocking(east[600:]) == 9  # the path ahead starts past MO 4
    assert k.blocking(np.zeros((0, 2))) is None
    # a carried MO is on the robot, not on the path
    k.tracks[4].state = CARRIED
    assert k.blocking(east) == 9
    assert [t.marker_id for t in k.obstacles()] == [9]
    assert [t.marker_id for t in k.obstacles(exclude=[9])] == []


def test_a_wider_belief_blocks_farther():
    k = knowledge()
    # σ_y = 0.2 m: b = 0.2 sqrt(χ²) = 0.4895; a path at d = 1.0 is within b + MARGIN = 1.1077
    track_at(k, 7, 5.0, 2.0, sx=0.05, sy=0.2)
    assert k.blocking(line(0.5, 3.0, 9.5, 3.0)) == 7
    assert k.blocking(line(0.5, 3.15, 9.5, 3.15)) is None


def test_planning_grid_holds_the_dilated_regions():
    k = knowledge()
    track_at(k, 7, 3.0, 2.0)
    grid = k.planning_grid()
    # the planner keeps the clearance from MOs too: MO radius + robot radius + inflation margin
    reach = 0.05 * math.sqrt(CHI2_95) + MO_RADIUS + k.clearance  # 0.8206
    assert grid.is_occupied([[3.0, 2.0 + reach - 0.05]])[0]
    assert not grid.is_occupied([[3.0, 2.0 + reach + 0.05]])[0]
    assert not k.planning_grid(exclude=[7]).is_occupied([[3.0, 2.0]])[0]
    assert not k.inflated.is_occupied([[3.0, 2.0]])[0]
    # the static map is inflated by the clearance
    assert grid.is_occupied([[6.0 - 0.3, 2.0]])[0] and not grid.is_occupied([[6.0 - 0.45, 2.0]])[0]


# ---------------------------------------------------------------- lidar-only trigger


def test_an_unexplained_lidar_return_on_the_path_triggers():
    k = knowledge()
    path = line(0.5, 2.0, 5.5, 2.0)
    assert not k.unknown_on(path)
    # robot at (1, 2) heading east; one ray straight ahead returns at 2 m: something at (3, 2)
    k.scan(pose(1.0, 2.0), scan([2.0]))
    assert k.unknown[40, 60]  # the cell of (3.0, 2.0)
    assert k.unknown.sum() == 1
    assert k.unknown_on(path)
    # grown by the robot radius: a path 0.2 m to the side still meets it, 0.45 m does not
    assert k.unknown_on(line(0.5, 2.2, 5.5, 2.2))
    assert not k.unknown_on(line(0.5, 2.45, 5.5, 2.45))
    assert not k.unknown_on(np.zeros((0, 2)))
    # an obstacle no known MO explains is also in the planning grid
    assert k.planning_grid().is_occupied([[3.0, 2.0]])[0]


def test_rays_rotate_with_the_heading():
    k = knowledge()
    # heading north from (3, 0.5), three rays at -0.1, 0, 0.1 rad: the middle one returns at 1.5 m
    k.scan(pose(3.0, 0.5, math.pi / 2), scan([math.inf, 1.5, math.inf], angle_min=-0.1, increment=0.1))
    assert k.unknown_on(line(2.0, 2.0, 4.0, 2.0))
    assert not k.unknown_on(line(0.5, 1.0, 1.5, 1.0))
    rows, cols = np.nonzero(k.unknown)
    assert (rows.tolist(), cols.tolist()) == ([40], [60])


def test_an_obstacle_off_the_path_does_not_trigger():
    k = knowledge()
    # return at (3, 3.2): 1.2 m north of a path along y = 2
    k.scan(pose(1.0, 2.0), scan([math.hypot(2.0, 1.2)], angle_min=math.atan2(1.2, 2.0)))
    assert k.unknown.sum() == 1
    assert not k.unknown_on(line(0.5, 2.0, 5.5, 2.0))
    assert k.unknown_on(line(0.5, 3.2, 5.5, 3.2))


def test_returns_the_map_explains_do_not_trigger():
    k = knowledge()
    # from (4, 2) heading east, the pillar's west face at x = 6 is 2 m ahead; 5 cm before it too
    k.scan(pose(4.0, 2.0), scan([2.0, 1.95], angle_min=0.0, increment=0.0))
    assert not k.unknown.any()
    assert not k.unknown_on(line(4.0, 2.0, 6.5, 2.0))
    # the outer wall, 1 m south
    k.scan(pose(2.0, 1.05, -math.pi / 2), scan([1.0]))
    assert not k.unknown.any()


def test_returns_beyond_the_trigger_range_or_with_no_echo_do_not_mark():
    k = knowledge()
    k.scan(pose(1.0, 2.0), scan([UNKNOWN_RANGE + 0.5, math.inf], increment=0.0))
    assert not k.unknown.any()
    k.scan(pose(1.0, 2.0), scan([UNKNOWN_RANGE - 0.1]))
    assert k.unknown.sum() == 1


def test_returns_a_known_mo_explains_do_not_trigger():
    k = knowledge()
    k.observe(pose(1.0, 2.0), [det(7, 2.0, 0.0)], 1.0)  # MO 7 at (3, 2)
    # its face 0.2 m nearer than its centre: within MO radius + 0.1 of the track
    k.scan(pose(1.0, 2.0), scan([1.8]))
    assert not k.unknown.any()
    assert not k.unknown_on(line(0.5, 2.0, 5.5, 2.0))
    # a return 0.5 m beyond the MO's centre is not explained by it (0.5 > 0.318 + 0.1)
    k.scan(pose(1.0, 1.0), scan([math.hypot(2.5, 1.0)], angle_min=math.atan2(1.0, 2.5)))  # (3.5, 2)
    assert k.unknown.sum() == 1


def test_a_new_track_explains_what_the_lidar_saw_before():
    k = knowledge()
    k.scan(pose(1.0, 2.0), scan([2.0]))
    assert k.unknown_on(line(0.5, 2.0, 5.5, 2.0))
    # then the camera sees marker 7 there: the return is the MO, not an unknown obstacle
    k.observe(pose(1.0, 2.0), [det(7, 2.05, 0.0)], 2.0)
    assert not k.unknown.any()
    assert not k.unknown_on(line(0.5, 2.0, 5.5, 2.0))


def test_rays_through_a_cell_clear_it():
    k = knowledge()
    k.scan(pose(1.0, 2.0), scan([2.0]))
    assert k.unknown_on(line(0.5, 2.0, 5.5, 2.0))
    # the obstacle has gone: the same ray now reaches 2.8 m and passes through (3, 2)
    k.scan(pose(1.0, 2.0), scan([2.8]))
    assert not k.unknown[40, 60]
    (row,), (col,) = k.static.world_to_cell([[3.8, 2.0]])
    assert k.unknown[row, col] and k.unknown.sum() == 1  # (3.8, 2.0) is marked instead
    # a ray with no echo clears the whole trigger range
    k.scan(pose(1.0, 2.0), scan([math.inf]))
    assert not k.unknown.any()
    assert not k.unknown_on(line(0.5, 2.0, 5.5, 2.0))


def test_the_mo_track_and_the_trigger_agree_on_the_mo_footprint():
    # the explanation radius is MO radius + 0.1 m: a bigger MO explains returns farther out
    small, big = knowledge(mu=0.45), knowledge(mu=0.9)
    for k in (small, big):
        k.observe(pose(1.0, 2.0), [det(7, 2.0, 0.0)], 1.0)
        k.scan(pose(1.0, 2.0), scan([1.55]))  # 0.45 m before the centre
    assert small.unknown.sum() == 1  # 0.45 > 0.318 + 0.1
    assert not big.unknown.any()  # 0.45 < 0.636 + 0.1
    assert observation.belief_ellipse(big.tracks[7].mean, big.tracks[7].cov).contains([[3.0, 2.0]])[0]
