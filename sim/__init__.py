"""The PyBullet robot process (namo-sim): world, robot, sensors, actions, Zenoh server."""
