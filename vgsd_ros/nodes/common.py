"""What every node shares: the discovery check, QoS profiles, throttled bad-input logs, main()."""

from __future__ import annotations

import os
import re
import signal
import sys
import threading
import time
from collections import deque
from collections.abc import Callable
from typing import Any

DISCOVERY_VAR = "ROS_AUTOMATIC_DISCOVERY_RANGE"


def check_discovery_range() -> None:
    """Refuse to start without an explicit discovery range.

    Left unset, Fast DDS multicasts discovery on every interface; on a network that forbids it
    (as on the machines this project is developed on) that must never happen by accident. Set
    LOCALHOST for one machine, SUBNET to reach other machines.
    """
    if not os.environ.get(DISCOVERY_VAR):
        sys.exit(
            f"{DISCOVERY_VAR} is not set: export {DISCOVERY_VAR}=LOCALHOST (one machine) or "
            f"SUBNET (a robot on the network) before starting a vgsd_ros node"
        )


def sensor_qos():
    from rclpy.qos import qos_profile_sensor_data

    return qos_profile_sensor_data


def reliable_qos(depth: int = 10):
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)


def latched_qos():
    """The last message kept for whoever subscribes later (reliable, transient local, depth 1):
    a policy started after the skill was published acts on it."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def service_qos():
    """Services keep every request: the default depth of 10 lost calls of a burst (11 of 20)."""
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE)


class BadInputLog:
    """Log each kind of bad input (topic, error, message with its numbers masked) when first seen
    and then at most every ``period_s`` with the count so far; nothing bad is dropped unsaid."""

    def __init__(self, logger: Any, period_s: float = 5.0) -> None:
        self._logger = logger
        self.period_s = period_s
        self.counts: dict[str, int] = {}
        self._last: dict[str, float] = {}

    @staticmethod
    def kind(topic: str, exc: Exception) -> str:
        return f"{topic}:{type(exc).__name__}:{re.sub(r'[-+]?(?:nan|inf|[0-9][0-9.eE+-]*)', '#', str(exc), flags=re.I)}"

    def bad_input(self, topic: str, exc: Exception) -> None:
        key = self.kind(topic, exc)
        self.counts[key] = self.counts.get(key, 0) + 1
        now = time.monotonic()
        if now - self._last.get(key, -float("inf")) >= self.period_s:
            self._last[key] = now
            n = self.counts[key]
            self._logger.error(
                f"dropped a message on {topic}: {exc} ({n} like it so far; logged at most every {self.period_s:g} s)"
            )


def declare_ranged(node: Any, name: str, default: Any, low: float, high: float, description: str = "") -> Any:
    """Declare a numeric parameter with its range in its descriptor (so ``ros2 param describe``
    shows it and later sets are checked too); a value out of range, or of the wrong type, ends
    the node with one line naming the parameter and the range."""
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException

    if isinstance(default, int):
        rng = {"integer_range": [IntegerRange(from_value=int(low), to_value=int(high), step=1)]}
    else:
        rng = {"floating_point_range": [FloatingPointRange(from_value=float(low), to_value=float(high), step=0.0)]}
    try:
        return node.declare_parameter(name, default, ParameterDescriptor(description=description, **rng)).value
    except (InvalidParameterValueException, InvalidParameterTypeException) as exc:
        # ROS types a parameter by how it is written: 5 is an integer, 5.0 a float
        hint = (
            f"; write it with a decimal point, e.g. {name}:={default!r}"
            if isinstance(exc, InvalidParameterTypeException) and isinstance(default, float)
            else ""
        )
        raise SystemExit(
            f"{node.get_name()}: parameter {name} must be a {type(default).__name__} in [{low:g}, {high:g}] "
            f"({exc.__class__.__name__.replace('InvalidParameter', '').replace('Exception', '').lower()}: {exc}){hint}"
        ) from None


def declare_choice(node: Any, name: str, default: str, choices: tuple[str, ...], description: str = "") -> str:
    """Declare a string parameter that must be one of ``choices``; any other value ends the node
    with one line naming them."""
    from rcl_interfaces.msg import ParameterDescriptor

    value = node.declare_parameter(
        name, default, ParameterDescriptor(description=f"{description} (one of {', '.join(choices)})")
    ).value
    if value not in choices:
        raise SystemExit(f"{node.get_name()}: parameter {name} must be one of {', '.join(choices)}, got {value!r}")
    return value


def wall_timer(node: Any, period_s: float, callback: Callable[[], None]) -> Any:
    """A timer on the steady (wall) clock. Under ``use_sim_time`` a node's own timers wait on
    ROS time, which only ``sim_node``'s ``/clock`` advances: the simulator's loop (it is the clock
    source) and housekeeping that must run while the sim waits would never fire."""
    from rclpy.clock import Clock, ClockType

    return node.create_timer(period_s, callback, clock=Clock(clock_type=ClockType.STEADY_TIME))


#: a node's report for /diagnostics: its level (``DiagnosticStatus.OK``, ``WARN``, ``ERROR``), a one-line message
#: and the values behind it
Report = tuple[bytes, str, dict[str, Any]]


def publish_diagnostics(node: Any, report: Callable[[], Report], period_s: float = 1.0) -> Any:
    """``report()`` on ``/diagnostics`` every ``period_s`` of wall time, as one
    ``diagnostic_msgs/DiagnosticStatus`` named after the node (its namespace included), which
    ``rqt_robot_monitor`` and the diagnostic aggregator read."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    pub = node.create_publisher(DiagnosticArray, "/diagnostics", reliable_qos())
    name = node.get_fully_qualified_name()

    def publish() -> None:
        level, message, values = report()
        status = DiagnosticStatus(
            level=level,
            name=name,
            message=message,
            hardware_id=name,
            values=[KeyValue(key=k, value=str(v)) for k, v in values.items()],
        )
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = node.get_clock().now().to_msg()
        pub.publish(msg)

    return wall_timer(node, period_s, publish)


class RateMeter:
    """Events per second over the last ``window_s`` of wall time (a node's own loop rate)."""

    def __init__(self, window_s: float = 2.0) -> None:
        self.window_s = window_s
        self.times: deque[float] = deque()

    def _forget(self, now: float) -> None:
        while self.times and self.times[0] < now - self.window_s:
            self.times.popleft()

    def tick(self) -> None:
        now = time.monotonic()
        self.times.append(now)
        self._forget(now)

    def rate(self) -> float:
        self._forget(time.monotonic())
        return len(self.times) / self.window_s


def warn_undeclared_parameters(node: Any) -> list[str]:
    """Warn about parameters given to ``node`` (``-p``, a params file's section for it) that it
    does not declare: rclpy ignores them without a word, so a misspelt name would silently leave
    the default in force. Returns their names."""
    declared = set(node.list_parameters([], 0).names)
    unknown = sorted(set(node._parameter_overrides) - declared)  # rclpy has no public accessor for these
    if unknown:
        node.get_logger().warning(
            f"parameters {unknown} are given but {node.get_name()} declares no such parameter; "
            f"they are ignored (declared: {', '.join(sorted(declared))})"
        )
    return unknown


def spin_node(make_node: Callable[[], Any], args: list[str] | None = None) -> int:
    """Create the node, spin it on a SingleThreadedExecutor, shut down cleanly on Ctrl-C; the
    exit code: 0, or the node's own ``exit_code`` where it sets one to end a job it was started
    for (``trainer_node`` in ``bags`` mode)."""
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    check_discovery_range()
    os.environ.setdefault("MUJOCO_GL", "egl")
    # Ctrl-C (or SIGTERM) only sets a flag that the loop below reads between callbacks (the wait
    # returns every 0.1 s). A KeyboardInterrupt raised wherever the signal lands can surface
    # inside rclpy's C++ message take as a RuntimeError and kill the node uncleanly; rclpy's own
    # handler would shut the context down under a running callback. Teardown runs in order below.
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    rclpy.init(args=args if args is not None else sys.argv, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    executor = SingleThreadedExecutor()
    try:
        node = make_node()
        warn_undeclared_parameters(node)
        executor.add_node(node)
        while rclpy.ok() and not stop.is_set() and getattr(node, "exit_code", None) is None:
            executor.spin_once(timeout_sec=0.1)
    except ExternalShutdownException:  # Ctrl-C no longer raises: it sets ``stop``
        pass
    finally:
        executor.shutdown(timeout_sec=1.0)
        if node is not None:
            close = getattr(node, "close", None)
            if close:
                close()
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return int(getattr(node, "exit_code", None) or 0)
