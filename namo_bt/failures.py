"""Why a leaf, or a mission, failed: a code beside the words.

A failing leaf returns ``self.fail(Failure.X, message)`` (:meth:`namo_bt.behaviours.base.MissionLeaf.fail`):
the message goes to its ``feedback_message`` as py_trees has it, the code to its
:attr:`failure` and to the blackboard's ``/failure`` (``{code, node, message}``, the latest
failure of any leaf, for a tree or a tool to read). When the whole tree fails, the mission's
``reason`` is the deepest failed leaf's message and its ``failure`` that leaf's code; the tick
loop's own ends (the robot lost, the time limit, ...) have their codes too. The exit code of
``namo-mission`` comes from the code (:attr:`Failure.exit_code`), never from the words.
"""

from __future__ import annotations

import enum

EXIT_FAILED, EXIT_ROBOT_LOST = 1, 3


class Failure(str, enum.Enum):
    """The failure codes (their values are what the report and the events say)."""

    # the mission's own ends (the tick loop)
    ROBOT_LOST = "ROBOT_LOST"  # the robot process was seen to die (its connection closed, its endpoint refuses)
    LINK_LOST = "LINK_LOST"  # the robot unreachable for longer than robot.yaml link.grace (an outage, or a hang)
    TAKEN_OVER = "TAKEN_OVER"  # the robot no longer obeys this executive (taken over, lease lapsed, refused)
    CONFLICTING_SENSING = "CONFLICTING_SENSING"  # a second publisher on a robot key
    SENSING_LOST = "SENSING_LOST"  # the robot is alive but its pose or scan stopped coming
    TIME_LIMIT = "TIME_LIMIT"  # the mission's time limit on the robot clock
    INTERRUPTED = "INTERRUPTED"  # Ctrl-C or SIGTERM
    TREE_FAILED = "TREE_FAILED"  # the tree failed and no leaf said why
    # the leaves'
    NO_WAY = "NO_WAY"  # no path, no option left: the goal cannot be reached from here
    BLOCKED = "BLOCKED"  # something blocks the path ahead (a blockage, handled by the tree)
    NOT_REMOVABLE = "NOT_REMOVABLE"  # an MO has no removal plan (no stand, no stock region)
    STUCK = "STUCK"  # a drive made no progress for the stuck time
    WORLD_CHANGED = "WORLD_CHANGED"  # the world model no longer allows what the leaf was doing
    LOAD_FAILED = "LOAD_FAILED"  # the manipulator did not load the MO
    UNLOAD_FAILED = "UNLOAD_FAILED"  # the manipulator did not put the MO down
    GOAL_REFUSED = "GOAL_REFUSED"  # the robot refused an action goal
    NOT_AT_GOAL = "NOT_AT_GOAL"  # the goal check: not within the goal tolerance
    NOT_CHOSEN = "NOT_CHOSEN"  # a condition on the decision: not this option
    BAD_INPUT = "BAD_INPUT"  # a port held nothing usable (a tree wired wrong, a forced option unknown)

    @property
    def exit_code(self) -> int:
        """``namo-mission``'s exit code for a mission that ended with this failure: 3 when the
        robot is lost, unreachable or no longer obeys (nothing more can be done with it), 1
        otherwise."""
        return EXIT_ROBOT_LOST if self in (Failure.ROBOT_LOST, Failure.LINK_LOST, Failure.TAKEN_OVER) else EXIT_FAILED
