"""BehaviorTree.CPP v4 control nodes as py_trees composites and decorators with ports.

py_trees' XML parser builds ``Sequence``, ``Fallback`` and ``Parallel`` itself, but with py_trees
attributes (``memory``, ``policy``) and without ``ReactiveSequence`` or ``RetryUntilSuccessful``.
Its node registry takes precedence over the built-ins, so registering these classes under
BT.CPP's names makes one XML file mean the same thing to py_trees, BT.CPP and Groot2:

============================ ==========================================================
XML (BT.CPP v4)              py_trees semantics
============================ ==========================================================
``Sequence``                 ``Sequence(memory=True)``: resumes at the running child,
                             restarts from the first after a failure
``ReactiveSequence``         ``Sequence(memory=False)``: re-ticks earlier children
``Fallback``                 ``Selector(memory=True)``
``ReactiveFallback``         ``Selector(memory=False)``
``Parallel``                 ``success_count`` 1 → SuccessOnOne, -1 → SuccessOnAll;
                             ``failure_count`` 1 (any failure fails)
``RetryUntilSuccessful``     ``Retry``, ``num_attempts`` read from its port at start
``Timeout msec``             fails the child after ``msec`` of **robot-clock** time
``Sleep msec``               RUNNING for ``msec`` of robot-clock time, then SUCCESS
``Inverter``, ``ForceSuccess``, ``ForceFailure``, ``AlwaysSuccess``, ``AlwaysFailure``
============================ ==========================================================

The classes are not registered in py_trees' global registry (``register=False``):
:func:`namo_bt.trees.node_registry` builds the parser's registry explicitly, injecting the robot
clock into ``Timeout``.

:data:`NODE_KINDS` is the one node-kind table: each kind of py_trees node, its BT.CPP type (the
``<TreeNodesModel>`` of :mod:`namo_bt.trees`, Groot2, ``tree.btlog``, ``tree.html``) and how
``snapshots.txt`` and ``tree.dot`` draw it (:mod:`namo_bt.observe.dumps`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import py_trees
from py_trees.common import ParallelPolicy, Status
from py_trees.ports import PortInformation, PortsMixin

Clock = Callable[[], float]


class Sequence(PortsMixin, py_trees.composites.Sequence, register=False):
    """BT.CPP ``Sequence``: tick children in order, resume at the running one.

    Args:
        name: node name
        children: child behaviours
    """

    INPUT_PORTS: dict[str, PortInformation] = {}
    OUTPUT_PORTS: dict[str, PortInformation] = {}

    def __init__(self, name: str, children=None, behaviour_class_name: str | None = None):
        super().__init__(name=name, memory=True, children=children,
                         behaviour_class_name=behaviour_class_name)


class ReactiveSequence(PortsMixin, py_trees.composites.Sequence, register=False):
    """BT.CPP ``ReactiveSequence``: re-tick every child from the first on each tick.

    Args:
        name: node name
        children: child behaviours
    """

    INPUT_PORTS: dict[str, PortInformation] = {}
    OUTPUT_PORTS: dict[str, PortInformation] = {}

    def __init__(self, name: str, children=None, behaviour_class_name: str | None = None):
        super().__init__(name=name, memory=False, children=children,
                         behaviour_class_name=behaviour_class_name)


class Fallback(PortsMixin, py_trees.composites.Selector, register=False):
    """BT.CPP ``Fallback``: try children in order until one does not fail; resume at the running one.

    Args:
        name: node name
        children: child behaviours
    """

    INPUT_PORTS: dict[str, PortInformation] = {}
    OUTPUT_PORTS: dict[str, PortInformation] = {}

    def __init__(self, name: str, children=None, behaviour_class_name: str | None = None):
        super().__init__(name=name, memory=True, children=children,
                         behaviour_class_name=behaviour_class_name)


class ReactiveFallback(PortsMixin, py_trees.composites.Selector, register=False):
    """BT.CPP ``ReactiveFallback``: like ``Fallback`` but re-ticks earlier children every tick.

    Args:
        name: node name
        children: child behaviours
    """

    INPUT_PORTS: dict[str, PortInformation] = {}
    OUTPUT_PORTS: dict[str, PortInformation] = {}

    def __init__(self, name: str, children=None, behaviour_class_name: str | None = None):
        super().__init__(name=name, memory=False, children=children,
                         behaviour_class_name=behaviour_class_name)


class Parallel(PortsMixin, py_trees.composites.Parallel, register=False):
    """BT.CPP ``Parallel``: tick all children every tick.

    Args:
        name: node name
        children: child behaviours
        success_count: 1 succeeds when one child succeeds, -1 when all do
        failure_count: only 1 (any failing child fails the parallel) is supported
    """

    INPUT_PORTS: dict[str, PortInformation] = {}
    OUTPUT_PORTS: dict[str, PortInformation] = {}

    def __init__(self, name: str, children=None, success_count: int = -1, failure_count: int = 1,
                 behaviour_class_name: str | None = None):
        children = children or []
        # XML attributes arrive as strings when the parser cannot apply the type hints.
        success_count, failure_count = int(success_count), int(failure_count)
        if failure_count != 1:
            raise ValueError(f"Parallel '{name}': failure_count={failure_count}; only 1 is supported")
        policy: ParallelPolicy.Base
        if success_count == 1:
            policy = ParallelPolicy.SuccessOnOne()
        elif success_count in (-1, len(children)):
            policy = ParallelPolicy.SuccessOnAll()
        else:
            raise ValueError(f"Parallel '{name}': success_count={success_count}; use 1 or -1")
        super().__init__(name=name, policy=policy, children=children,
                         behaviour_class_name=behaviour_class_name)


class RetryUntilSuccessful(PortsMixin, py_trees.decorators.Retry, register=False):
    """BT.CPP ``RetryUntilSuccessful``: re-run the child after a failure, at most ``num_attempts`` runs.

    ``num_attempts`` is a port, so ``num_attempts="{max_attempts}"`` takes M from the blackboard
    (the mission writes it from ``configs/estimators.yaml``) and ``num_attempts="5"`` is a constant.

    Args:
        name: node name
        child: the decorated behaviour
    """

    INPUT_PORTS = {
        "num_attempts": PortInformation(int, required=True, description="maximum number of attempts"),
    }
    OUTPUT_PORTS: dict[str, PortInformation] = {}

    def __init__(self, name: str, child: py_trees.behaviour.Behaviour,
                 behaviour_class_name: str | None = None):
        super().__init__(name=name, child=child, num_failures=1,
                         behaviour_class_name=behaviour_class_name)

    def initialise(self) -> None:
        """Read the attempt limit and reset the failure count."""
        attempts = self.get_input("num_attempts")
        if attempts < 1:
            raise ValueError(f"{self.name}: num_attempts={attempts} must be >= 1")
        self.num_failures = attempts
        super().initialise()

    def update(self) -> Status:
        """py_trees' ``Retry``, with feedback a reader understands (``attempt 2 of at most 5``)."""
        status = super().update()
        n, attempt = self.num_failures, self.failures + (status != Status.FAILURE)
        self.feedback_message = {
            Status.RUNNING: f"attempt {attempt} of at most {n}",
            Status.SUCCESS: f"succeeded at attempt {attempt} of at most {n}",
            Status.FAILURE: f"all {n} attempts failed",
        }[status]
        return status


class Timeout(PortsMixin, py_trees.decorators.Decorator, register=False):
    """BT.CPP ``Timeout``: fail the child once ``msec`` of robot-clock time have passed.

    py_trees' own ``Timeout`` uses ``time.monotonic``; missions run on the robot clock (lockstep
    simulation runs faster than real time), so this one reads the injected clock instead.

    Args:
        name: node name
        child: the decorated behaviour
        clock: returns the robot clock [s]
        msec: the time limit [ms]
    """

    INPUT_PORTS = {"msec": PortInformation(int, required=True, description="time limit [ms], robot clock")}
    OUTPUT_PORTS: dict[str, PortInformation] = {}

    def __init__(self, name: str, child: py_trees.behaviour.Behaviour, clock: Clock,
                 behaviour_class_name: str | None = None):
        super().__init__(name=name, child=child, behaviour_class_name=behaviour_class_name)
        self.clock = clock
        self.deadline = 0.0

    def initialise(self) -> None:
        """Start the deadline from the robot clock."""
        self.deadline = self.clock() + self.get_input("msec") / 1000.0
        self.feedback_message = f"deadline at t={self.deadline:.2f} s"

    def update(self) -> Status:
        """Fail when the deadline passed while the child still runs, else mirror the child."""
        status = self.decorated.status
        if status == Status.RUNNING and self.clock() >= self.deadline:
            self.feedback_message = f"timed out at t={self.clock():.2f} s"
            return Status.FAILURE
        if status == Status.RUNNING:
            self.feedback_message = f"{self.deadline - self.clock():.2f} s left"
        else:
            self.feedback_message = f"child {status.value}"
        return status

    def terminate(self, new_status: Status) -> None:
        """Stop a still-running child when the timeout fails it."""
        if new_status == Status.FAILURE and self.decorated.status == Status.RUNNING:
            self.decorated.stop(Status.INVALID)


class Sleep(PortsMixin, py_trees.behaviour.Behaviour, register=False):
    """BT.CPP ``Sleep``: RUNNING until ``msec`` of robot-clock time have passed, then SUCCESS.

    Args:
        name: node name
        clock: returns the robot clock [s]
        msec: how long [ms], robot clock
    """

    INPUT_PORTS = {"msec": PortInformation(int, required=True, description="duration [ms], robot clock")}
    OUTPUT_PORTS: dict[str, PortInformation] = {}

    def __init__(self, name: str, clock: Clock, behaviour_class_name: str | None = None):
        super().__init__(name=name, behaviour_class_name=behaviour_class_name)
        self.clock = clock
        self.until = 0.0

    def initialise(self) -> None:
        """Start the wait on the robot clock."""
        self.until = self.clock() + self.get_input("msec") / 1000.0

    def update(self) -> Status:
        """Succeed once the time has passed."""
        left = self.until - self.clock()
        if left > 0:
            self.feedback_message = f"{left:.1f} s left"
            return Status.RUNNING
        self.feedback_message = "slept"
        return Status.SUCCESS


class Inverter(PortsMixin, py_trees.decorators.Inverter, register=False):
    """BT.CPP ``Inverter``: swap success and failure.

    Args:
        name: node name
        child: the decorated behaviour
    """

    INPUT_PORTS: dict[str, PortInformation] = {}
    OUTPUT_PORTS: dict[str, PortInformation] = {}


class ForceSuccess(PortsMixin, py_trees.decorators.FailureIsSuccess, register=False):
    """BT.CPP ``ForceSuccess``: a finished child always succeeds.

    Args:
        name: node name
        child: the decorated behaviour
    """

    INPUT_PORTS: dict[str, PortInformation] = {}
    OUTPUT_PORTS: dict[str, PortInformation] = {}


class ForceFailure(PortsMixin, py_trees.decorators.SuccessIsFailure, register=False):
    """BT.CPP ``ForceFailure``: a finished child always fails.

    Args:
        name: node name
        child: the decorated behaviour
    """

    INPUT_PORTS: dict[str, PortInformation] = {}
    OUTPUT_PORTS: dict[str, PortInformation] = {}


# py_trees makes Success and Failure with meta.create_behaviour_from_function: no static type
class AlwaysSuccess(PortsMixin, py_trees.behaviours.Success, register=False):  # type: ignore[valid-type, misc]
    """BT.CPP ``AlwaysSuccess`` leaf.

    Args:
        name: node name
    """

    INPUT_PORTS: dict[str, PortInformation] = {}
    OUTPUT_PORTS: dict[str, PortInformation] = {}


class AlwaysFailure(PortsMixin, py_trees.behaviours.Failure, register=False):  # type: ignore[valid-type, misc]
    """BT.CPP ``AlwaysFailure`` leaf.

    Args:
        name: node name
    """

    INPUT_PORTS: dict[str, PortInformation] = {}
    OUTPUT_PORTS: dict[str, PortInformation] = {}


#: BT.CPP's built-in nodes: Groot2 knows them, so they stay out of the generated TreeNodesModel.
BUILTIN_NODES: dict[str, type] = {
    cls.__name__: cls
    for cls in (Sequence, ReactiveSequence, Fallback, ReactiveFallback, Parallel,
                RetryUntilSuccessful, Timeout, Sleep, Inverter, ForceSuccess, ForceFailure,
                AlwaysSuccess, AlwaysFailure)
}


@dataclass(frozen=True)
class NodeKind:
    """A kind of tree node: what BT.CPP calls it and how the tree's dumps draw it.

    Attributes:
        base: the py_trees class of the kind (a node is of the first kind of
            :data:`NODE_KINDS` whose base its class derives from)
        btcpp: BT.CPP's node type, ``Control``, ``Decorator`` or, for a leaf, ``Action``
            unless its class says otherwise (``BT_KIND = "Condition"``; :func:`btcpp_type`)
        name: the kind in the legends of ``snapshots.txt`` and ``tree.dot``
        mark: its mark in ``snapshots.txt``
        shape: its Graphviz shape in ``tree.dot``
        colour: its Graphviz fill colour in ``tree.dot``
    """

    base: type
    btcpp: str
    name: str
    mark: str
    shape: str
    colour: str


#: every kind of node, most specific first: the last one is any leaf
NODE_KINDS: tuple[NodeKind, ...] = (
    NodeKind(py_trees.composites.Selector, "Control", "Fallback", "{o}", "octagon", "cyan"),
    NodeKind(py_trees.composites.Sequence, "Control", "Sequence", "{-}", "box", "orange"),
    NodeKind(py_trees.composites.Parallel, "Control", "Parallel", "/_/", "parallelogram", "gold"),
    NodeKind(py_trees.decorators.Decorator, "Decorator", "decorator", "-^-", "ellipse", "ghostwhite"),
    NodeKind(py_trees.behaviour.Behaviour, "Action", "leaf", "-->", "ellipse", "gray"),
)


def node_kind(node: Any) -> NodeKind:
    """The kind of a behaviour or of a behaviour class."""
    cls = node if isinstance(node, type) else type(node)
    return next(k for k in NODE_KINDS if issubclass(cls, k.base))


def btcpp_type(node: Any) -> str:
    """BT.CPP's type of a behaviour or of a behaviour class: its kind's, or for a leaf its
    class's ``BT_KIND`` where it has one (``Condition``)."""
    kind = node_kind(node)
    return str(getattr(node, "BT_KIND", kind.btcpp)) if kind.btcpp == "Action" else kind.btcpp
