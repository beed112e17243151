"""Messages into a Scene: the same for rclpy's messages (live), rosbags' (a bag), which share field names, and
amb/state and amb/contact taken raw (CDR bytes, ``hil.cdr``: a third of the cost of rclpy's deserialising).

``Feed(scene, namespace)`` routes one message of a topic the view reads (``TOPICS``, relative names as in
``hil.interface``) to the Scene's method. A message the Scene cannot read (bad JSON, missing joints, a
non-finite value) is skipped and counted in ``skipped``: the view never stops for one bad message.
"""

from __future__ import annotations

import json
import math

from ..hil import interface as I
from ..hil.cdr import decode_joint_state, decode_vector3_stamped
from .scene import Scene

TOPICS = (I.CONFIG, I.STATE, I.CONTACT, I.DIAGNOSTICS, I.LAW_STATE)
_NAMES = {t.lstrip("/"): t for t in TOPICS}


def stamp_ns(msg) -> int:
    stamp = msg.header.stamp
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


class Feed:
    """Routes messages to ``scene``. ``namespace``: the pair whose /diagnostics statuses count (None: any
    plant's and controller's, as in a bag, which holds one pair)."""

    def __init__(self, scene: Scene, namespace: str | None = None):
        self.scene = scene
        self.namespace = None if namespace is None else "/" + namespace.strip("/")
        self._joints: list[int] | None = None
        self.counts = dict.fromkeys(TOPICS, 0)
        self.skipped = 0

    def who(self, status_name: str) -> str | None:
        """"plant" or "controller" for a status of the pair's nodes, else None."""
        for node, suffix in ((I.PLANT_NODE, I.PLANT_STATUS), (I.CONTROLLER_NODE, ": controller")):
            if self.namespace is None and status_name.endswith(suffix):
                return node
            if status_name == (self.namespace.rstrip("/") + "/" + node + suffix if self.namespace else ""):
                return node
        return None
    def __call__(self, topic: str, msg) -> None:
        """One message of ``topic`` (a name of TOPICS, with or without the leading /, no namespace)."""
        name = _NAMES[topic.lstrip("/")]
        try:
            getattr(self, "_" + name.strip("/").replace("amb/", ""))(msg)
        except (ValueError, KeyError, TypeError, IndexError, AttributeError):
            self.skipped += 1
            return
        self.counts[name] += 1

    def _config(self, msg) -> None:
        self.scene.config(msg.data)

    def _state(self, msg) -> None:
        if isinstance(msg, (bytes, memoryview)):          # taken raw: CDR (live)
            stamp, names, p, _ = decode_joint_state(msg)
        else:
            stamp, names, p = stamp_ns(msg), msg.name, msg.position
        if self._joints is None:
            self._joints = [list(names).index(j) for j in I.BODY_JOINTS]
        i = self._joints
        values = (float(p[i[0]]), float(p[i[1]]), float(p[i[2]]), float(p[i[3]]))
        if not all(map(math.isfinite, values)):
            raise ValueError("non-finite state")
        self.scene.state(stamp, *values)

    def _contact(self, msg) -> None:
        if isinstance(msg, (bytes, memoryview)):
            stamp, *values = decode_vector3_stamped(msg)
        else:
            v = msg.vector
            stamp, values = stamp_ns(msg), [float(v.x), float(v.y), float(v.z)]
        if not all(map(math.isfinite, values)):
            raise ValueError("non-finite contact")
        self.scene.contact(stamp, *values)

    def _diagnostics(self, msg) -> None:
        for status in msg.status:
            who = self.who(status.name)
            if who is not None:
                level = status.level if isinstance(status.level, int) else ord(status.level)
                self.scene.status(who, level, status.message, {kv.key: kv.value for kv in status.values})

    def _law_state(self, msg) -> None:
        json.loads(msg.data)            # a ValueError here, not inside the Scene
        self.scene.law_state(msg.data)
