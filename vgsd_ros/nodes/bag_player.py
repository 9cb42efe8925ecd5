"""bag_player: replay a rosbag2 bag onto its topics, for installs without ``ros2 bag play``.

Messages go out as the bag's own CDR bytes (no deserialise/serialise round trip), at the bag's
pace times ``rate``. Camera topics use the sensor-data QoS; everything else is reliable with a deep
queue, so a subscriber that is up before playback gets every message.
"""

from __future__ import annotations

import importlib
import sys
import time
from pathlib import Path

from rclpy.node import Node

from vgsd_ros.data.bag_reader import bag_messages, open_bag
from vgsd_ros.nodes.common import check_discovery_range, declare_ranged, reliable_qos, sensor_qos


def message_class(msgtype: str) -> type:
    """The rclpy class of a 'pkg/msg/Name' type."""
    pkg, _, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def is_camera_topic(topic: str) -> bool:
    return "image" in topic or "camera" in topic


class BagPlayer(Node):
    def __init__(self) -> None:
        super().__init__("bag_player")
        self.bag = self.declare_parameter("bag", "").value
        self.rate = declare_ranged(self, "rate", 1.0, 1e-3, 1e6, "playback speed, 1 = as recorded")
        self.topics = list(self.declare_parameter("topics", [""]).value or [])
        self.wait_for_subscribers = int(self.declare_parameter("wait_for_subscribers", 0).value)
        self.wait_timeout_s = float(self.declare_parameter("wait_timeout_s", 10.0).value)
        self.linger_s = float(self.declare_parameter("linger_s", 0.5).value)
        self.topics = [t for t in self.topics if t]
        if not self.bag:
            raise SystemExit("bag_player: parameter 'bag' (a rosbag2 directory) is required")

    def play(self) -> int:
        """Publish the whole bag; returns the number of messages sent."""
        reader = open_bag(Path(self.bag))  # a ValueError naming the bag: main() exits 1
        sent = 0
        try:
            conns = [
                c
                for c in reader.connections
                if not self.topics or c.topic in self.topics or c.topic.lstrip("/") in self.topics
            ]
            pubs = {}
            for c in conns:
                if c.topic not in pubs:
                    qos = sensor_qos() if is_camera_topic(c.topic) else reliable_qos(depth=1000)
                    # Absolute names in the bag are made relative, so a namespace applies to them.
                    pubs[c.topic] = self.create_publisher(message_class(c.msgtype), c.topic.lstrip("/"), qos)
            self._wait_for_subscribers(list(pubs.values()))
            t0_bag = None
            t0_wall = time.monotonic()
            # a damaged file stops the playback with how far it got (bag_messages)
            for conn, t_ns, raw in bag_messages(reader, conns, Path(self.bag)):
                if t0_bag is None:
                    t0_bag = t_ns
                delay = (t_ns - t0_bag) / 1e9 / self.rate - (time.monotonic() - t0_wall)
                if delay > 0:
                    time.sleep(delay)
                pubs[conn.topic].publish(bytes(raw))
                sent += 1
        finally:
            reader.close()
        self.get_logger().info(f"played {sent} messages from {self.bag}")
        return sent

    def _wait_for_subscribers(self, pubs: list) -> None:
        if self.wait_for_subscribers <= 0:
            return
        deadline = time.monotonic() + self.wait_timeout_s
        while time.monotonic() < deadline:
            if all(p.get_subscription_count() >= self.wait_for_subscribers for p in pubs):
                return
            time.sleep(0.05)
        self.get_logger().warning("not every topic has its subscribers; playing anyway")


def main(args: list[str] | None = None) -> None:
    import rclpy

    check_discovery_range()
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(args=args if args is not None else sys.argv, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    code = 0
    try:
        node = BagPlayer()
        if node.play() == 0:
            node.get_logger().error(f"bag {node.bag}: no message on the topics to play")
            code = 1
        time.sleep(node.linger_s)  # let reliable messages drain before the publishers go
    except ValueError as exc:  # from play(): a missing, unreadable or damaged bag
        node.get_logger().error(str(exc))
        code = 1
    except KeyboardInterrupt:
        pass
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    sys.exit(code)


if __name__ == "__main__":
    main()
