"""namo_bt.observe: how a mission is watched and kept, read by people and their tools.

- :mod:`~namo_bt.observe.recording`: the run directory's events, snapshots, truth and report;
- :mod:`~namo_bt.observe.console`: the console's one line per event;
- :mod:`~namo_bt.observe.dumps`: the tree as text and Graphviz;
- :mod:`~namo_bt.observe.groot2`: the live Groot2 server, the tree's uids and its one status tracker;
- :mod:`~namo_bt.observe.btlog`: ``tree.btlog``, BehaviorTree.CPP's FileLogger2 format;
- :mod:`~namo_bt.observe.tree_html`: ``tree.html``, the browser replay;
- :mod:`~namo_bt.observe.plots`: ``trajectory.png`` and the decision plots;
- :mod:`~namo_bt.observe.plain`: plain JSON of what is recorded (``jsonable``).
- :mod:`~namo_bt.observe.bag`: ``mission.mcap``, the mission as a rosbag2 bag (the recorder);
  :mod:`~namo_bt.observe.rosmsg` its topics as ROS 2 messages, :mod:`~namo_bt.observe.mcap_bag`
  the rosbag2 MCAP container, :mod:`~namo_bt.observe.foxglove_live` the same topics live
  (``--foxglove``), :mod:`~namo_bt.observe.bag_picture` a bag drawn in the Foxglove layout's panels.

Nothing here changes what the robot does: the mission calls in, nothing calls back.
"""
