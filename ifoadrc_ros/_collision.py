"""Name collisions: a second plant or controller on the topics of a stack (rclpy-free).

Each loop topic of a stack has one publisher: the plant publishes ``measurement`` (and the
stack's clock, ``/clock`` or ``/NS/clock``, when ``clock_rate_hz`` > 0), the controller ``command``
and ``estimates``. Another publisher on one of them is another plant or controller on the same
topics (a second stack in the same namespace and ``ROS_DOMAIN_ID``, a node started twice): their
messages would interleave. A node that finds another node of its own fully qualified name at its
start is a newcomer too (the name shows before its publishers do).

:class:`CollisionCheck` asks the ROS graph through the node's own queries (``count_publishers``
per topic, ``get_publishers_info_by_topic`` for the names only when a count is above one,
``get_node_names_and_namespaces``) and decides who goes:

* the **newcomer** (the other one was there at this node's first look at the graph, or appeared
  within :data:`NEWCOMER_S` of the node's creation: DDS discovery can take that long) is **refused**:
  one ERROR line naming the topic, the other node and :data:`ADVICE`, exit code :data:`EXIT_REFUSED`;
* the **incumbent** gives a newcomer :data:`YIELD_S` to refuse and leave; one that stays is a
  **fault** (before this node's first step: refused, :data:`EXIT_REFUSED`).

Discovery is bounded by :meth:`CollisionCheck.settled`, which a plant's first step waits for:
DDS mostly finds the participants already on the domain together (one per process, counted as
the publishers of ``ros_discovery_info``), so once a first other participant is known, the rest
follow within :data:`DISCOVERY_MARGIN_S`; with no other participant at all (a composed stack alone
on its domain) the wait ends :data:`SETTLE_S` after the node was made. A controller answers a
running plant (a first measurement after t = 0) only :data:`SETTLE_S` after the first other
participant (no start is delayed by it). A plant that receives a command before it sent its first
measurement is answered by a controller of another plant's loop: refused at once.

:class:`RewindCheck` reads the measurement stamps instead: the measurement time going back twice
within :data:`REWIND_MIN_STEPS` controller steps is two plants' samples interleaving (a restarted
plant goes back once, after thousands of steps); the controller trips its fault at once.

Subscribers (the recorder, ``ifoadrc observe``, a viewer) and ``ifoadrc param`` publish none of
these topics and are never counted; a retransmission comes from the same publisher.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Callable, Sequence

__all__ = ["EXIT_REFUSED", "CHECK_PERIOD_S", "SETTLE_S", "NEWCOMER_S", "DISCOVERY_MARGIN_S", "YIELD_S",
           "NAME_WAIT_S", "REWIND_MIN_STEPS", "ADVICE", "PARTICIPANTS_TOPIC", "Verdict", "CollisionCheck",
           "RewindCheck"]

#: exit code of a plant or controller refused (another one publishes its topics)
EXIT_REFUSED = 2
#: period of the in-run graph check (s): a few graph queries (0.04-0.1 ms a check), never on a tick's path
CHECK_PERIOD_S = 0.1
#: start-up wait (s) when no other participant shows up (a composed stack alone on its domain):
#: above the slowest discovery of a running participant measured on the loaded box (3.2 s)
SETTLE_S = 3.5
#: a publisher seen this soon (s) after the node was made was there before it: localhost discovery
#: of a running participant took up to 3.2 s on a loaded 2-core box (docs/ros.md)
NEWCOMER_S = 4.0
#: a plant's start-up wait (s) after the first other participant is discovered: two participants
#: already on the domain were found within 0.12 s of each other in 17 of 20 probes, 2.0 s apart at
#: worst; the commands of a running loop refuse a plant that missed the other one (docs/ros.md)
DISCOVERY_MARGIN_S = 0.5
#: the topic every DDS participant of ROS 2 publishes on (one publisher per process)
PARTICIPANTS_TOPIC = "ros_discovery_info"
#: time (s) an incumbent gives a newcomer to refuse and leave before it is a fault: longer than the
#: newcomer's own window (:data:`NEWCOMER_S`, it may discover the incumbent that late) and its exit
YIELD_S = 6.0
#: longest wait (s) for the node name of a discovered publisher (DDS announces it after the endpoint)
NAME_WAIT_S = 1.0
#: two measurement-time rewinds closer than this many controller steps are two plants interleaving
REWIND_MIN_STEPS = 100
#: what to do about a collision (the end of every collision line)
ADVICE = "start one of them in another namespace (ifoadrc stack --namespace NS, -r __ns:=/NS) or ROS_DOMAIN_ID"

_UNKNOWN = "_UNKNOWN_"  # rmw's placeholder for a node it has not learned the name of yet


@dataclass(frozen=True)
class Verdict:
    """What :meth:`CollisionCheck.poll` found.

    Attributes
    ----------
    action : str
        ``""`` (alone on its topics), ``"wait"`` (another publisher is there: do not start yet),
        ``"refuse"`` (this node is the newcomer) or ``"fault"`` (the other one stayed
        :data:`YIELD_S`).
    cause : str
        One line naming the topic, the other node and :data:`ADVICE` (``""`` when alone).
    """

    action: str = ""
    cause: str = ""


_ALONE = Verdict()


def _fq(name: str, namespace: str) -> str:
    return f"{namespace.rstrip('/')}/{name}"


class CollisionCheck:
    """Another publisher on the topics only this node publishes (see the module docstring).

    Parameters
    ----------
    node : rclpy.node.Node
        The node (its graph queries and fully qualified name).
    role : str
        ``plant`` or ``controller`` (the word in the cause).
    clock : callable, optional
        Monotonic time in s (default ``time.monotonic``).
    """

    def __init__(self, node: Any, role: str, clock: Callable[[], float] = time.monotonic) -> None:
        self._node = node
        self.role = role
        self.own = node.get_fully_qualified_name()
        self._clock = clock
        self._created = clock()
        self._first: float | None = None  # first look at the graph
        self._since: float | None = None  # the other publisher first seen
        self._remote: float | None = None  # another participant (process) first seen
        if self._participants() > 1:  # found while the node was being built
            self._remote = self._created

    def settled(self, margin_s: float = DISCOVERY_MARGIN_S) -> bool:
        """True once discovery is done (module docstring): after the first :meth:`poll`, and
        ``margin_s`` after another participant was first seen or, with none seen, :data:`SETTLE_S`
        after the check was made (a plant's first step waits for it).

        Parameters
        ----------
        margin_s : float, optional
            Wait after the first other participant (s).
        """
        if self._first is None:
            return False
        now = self._clock()
        if self._remote is None:
            return now - self._created >= SETTLE_S
        return now - self._remote >= margin_s

    def _participants(self) -> int:
        """DDS participants (processes) discovered, this one included."""
        return len(self._node.get_publishers_info_by_topic(PARTICIPANTS_TOPIC, no_mangle=True))

    def _other(self, publishers: Sequence[Any], names: bool) -> tuple[str, list[str]] | None:
        """``(topic, other nodes)`` of the first topic with another publisher, ``("", [own])`` for
        another node of this name (looked for when ``names``), else None."""
        node = self._node
        for pub in publishers:
            topic = pub.topic_name
            if node.count_publishers(topic) <= 1:
                continue
            names = [_fq(i.node_name, i.node_namespace) for i in node.get_publishers_info_by_topic(topic)]
            if self.own in names:
                names.remove(self.own)  # this node's own publisher (one per topic)
            if names:  # else the count saw a publisher that has gone since
                return topic, names
        if names and sum(1 for n, ns in node.get_node_names_and_namespaces() if _fq(n, ns) == self.own) > 1:
            return "", [self.own]
        return None

    def poll(self, publishers: Sequence[Any]) -> Verdict:
        """Look at the graph once.

        Parameters
        ----------
        publishers : sequence of rclpy.publisher.Publisher
            This node's publishers whose topics nobody else may publish (one each).

        Returns
        -------
        Verdict
        """
        now = self._clock()
        if self._first is None:
            self._first = now
        if self._remote is None and self._participants() > 1:
            self._remote = now
        newcomer = now <= max(self._first, self._created + NEWCOMER_S)  # whatever it sees was there first
        # a node of this name that publishes none of these topics is no threat to a running loop: only a
        # newcomer refuses on a name (an incumbent sees a newcomer's name during all its construction)
        other = self._other(publishers, names=newcomer)
        if other is None:
            self._since = None
            return _ALONE
        if self._since is None:
            self._since = now
        topic, names = other
        known = sorted({n for n in names if _UNKNOWN not in n})
        if not known and now - self._since < NAME_WAIT_S:
            return Verdict("wait")
        who = ", ".join(known) or "(its name is not discovered)"
        if topic:
            twin = " (a node with this node's name: started twice?)" if self.own in known else ""
            cause = f"another {self.role} publishes {topic}: node {who}{twin}; {ADVICE}"
        else:
            cause = f"another node is named {self.own} (a {self.role} started twice?); {ADVICE}"
        if self._since <= max(self._first, self._created + NEWCOMER_S):
            return Verdict("refuse", cause)
        if now - self._since >= YIELD_S:
            return Verdict("fault", cause)
        return Verdict("wait", cause)


class RewindCheck:
    """Measurement time going back twice within :data:`REWIND_MIN_STEPS` steps.

    Parameters
    ----------
    min_steps : int, optional
        Steps that must lie between two rewinds of one plant (a restart).
    """

    def __init__(self, min_steps: int = REWIND_MIN_STEPS) -> None:
        self.min_steps = int(min_steps)
        self._last: int | None = None

    def rewound(self, steps: int) -> bool:
        """Record a rewind at step count ``steps``; True when the previous one is closer than
        ``min_steps`` steps (samples of two plants)."""
        close = self._last is not None and steps - self._last < self.min_steps
        self._last = steps
        return close

    def reset(self) -> None:
        """Forget the last rewind (after a fault was cleared)."""
        self._last = None
