"""namo_bt.transport: how the executive and the robot talk.

- :mod:`~namo_bt.transport.protocol`: the namo wire's contract (key expressions, codecs,
  signatures), shared with the robot process (``sim`` imports it and nothing else of the
  executive);
- :mod:`~namo_bt.transport.ros2`: rmw_zenoh's wire (CDR, type hashes, attachments, graph tokens);
- :mod:`~namo_bt.transport.link`: the executive's client of one robot, over either wire;
- :mod:`~namo_bt.transport.namo_wire`, :mod:`~namo_bt.transport.ros2_wire`: the two wires under it;
- :mod:`~namo_bt.transport.arguments`: the clock and wire arguments of both commands;
- :mod:`~namo_bt.transport.router`: a Zenoh router for robot and executive on two hosts.

Kept light: importing the package imports nothing (``sim`` imports ``protocol`` without zenoh's
client side or the ROS 2 type store).
"""
