"""``assembly_assist replay BAG --rate R``: publish a recorded bag into the live topics.

What ``ros2 bag play`` does on a full ROS install: the messages go out in recorded order with
their recorded spacing divided by R, serialized as recorded (CDR, published raw with rclpy),
with the topics' QoS of INTERFACES.md and a history of ``node_util.BURST_DEPTH``, so that a bag
played at any rate arrives whole at a subscriber as deep (infer_node's). By default only the
action topics are played (not the recorded predictions), so that a live infer_node answers.
Bags of infer_node (MCAP, also cut short by a crash) and of ``ros2 bag record`` (MCAP or
sqlite3) are accepted; BAG may also be a folder of bags, played one after the other (the
timing restarts with each bag).
"""
from __future__ import annotations

import importlib
import sys
import time

from assembly_assist.interfaces import INPUT_KEYS, TOPICS, qos_of_topic
from assembly_assist.io.bags import CUSTOM, BagError, bag_custom_data, bag_messages, find_bags
from assembly_assist.ros.node_util import deep_qos
from assembly_assist.ros.processes import keep_ros_local

DISCOVERY_TIMEOUT = 10.0     # s to wait for a subscriber of every played topic
#: s to wait after our publishers match before the first message: the subscriber's side of a
#: match comes on its own, and a reader drops what a writer it does not know yet sends (a
#: replay into a fresh infer_node lost its first messages once, in a test run under load).
SETTLE = 1.0


def input_topics(bag):
    """The action topic names of ``bag`` (as it recorded them, else the defaults)."""
    custom = bag_custom_data(bag) if bag.is_dir() else {}
    return [custom.get(CUSTOM + key, TOPICS[key]) for key in INPUT_KEYS]


def message_class(msgtype):
    """The rclpy message class of a type name such as ``std_msgs/msg/String``."""
    package, _, name = msgtype.split('/')
    try:
        return getattr(importlib.import_module(f'{package}.msg'), name)
    except (ImportError, AttributeError):
        raise BagError(f'cannot publish {msgtype}: its Python message package is not '
                       'installed') from None


def play(node, bags, rate=1.0, wait=DISCOVERY_TIMEOUT, log=print):
    """Publish each bag's [(topic, msgtype, stamp ns, CDR bytes)] in turn, timing / ``rate``."""
    from rclpy.duration import Duration
    publishers = {}
    for topic, msgtype, _, _ in (m for messages in bags for m in messages):
        if topic not in publishers:
            publishers[topic] = node.create_publisher(message_class(msgtype), topic,
                                                      deep_qos(qos_of_topic(topic)))
    deadline = time.monotonic() + wait
    while (any(p.get_subscription_count() == 0 for p in publishers.values())
           and time.monotonic() < deadline):
        time.sleep(0.02)
    lonely = sorted(t for t, p in publishers.items() if p.get_subscription_count() == 0)
    if lonely:
        log(f'replay: no subscriber after {wait:g} s on {", ".join(lonely)}; playing anyway')
    elif wait > 0:
        time.sleep(SETTLE)
    for messages in bags:
        start = time.monotonic()
        for topic, _, stamp, data in messages:
            delay = start + (stamp - messages[0][2]) / 1e9 / rate - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            publishers[topic].publish(data)
    for publisher in publishers.values():
        publisher.wait_for_all_acked(Duration(seconds=5))
    return sum(len(messages) for messages in bags)


def load_bags(path, topics=None):
    """The messages to play of each bag at ``path``: ``topics``, else the bag's action topics."""
    return [bag_messages(bag, set(topics or input_topics(bag))) for bag in find_bags(path)]


def run(args):
    """Entry point of ``assembly_assist replay``; returns the exit code."""
    if args.rate <= 0:
        print(f'replay: --rate must be positive (got {args.rate})', file=sys.stderr)
        return 2
    try:
        bags = load_bags(args.bag, args.topics)
    except BagError as error:
        print(f'replay: {error}', file=sys.stderr)
        return 1
    keep_ros_local()
    import rclpy
    rclpy.init()
    node = rclpy.create_node('assembly_assist_replay')
    try:
        count = play(node, bags, args.rate)
        print(f'replay: published {count} messages from {args.bag} at rate {args.rate:g}')
    except BagError as error:
        print(f'replay: {error}', file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0
