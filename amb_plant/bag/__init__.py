"""rosbag2 recording and reading without ROS: the ``rosbags`` library with the Jazzy typestore.

- ``format``: what a bag is here (metadata version 9, storages, typestore, QoS, topic names) and ``BagError``;
- ``writer``: ``BagWriter``, CDR bytes or typestore messages into a bag that is closed whatever happens;
- ``reader``: ``BagReader`` / ``read_bag``, streaming, every failure one line naming the path;
- ``unclosed``: reading what a killed recording left (no metadata.yaml);
- ``reindex``: making such a bag complete (``amb bag reindex``);
- ``result_bag``: typestore messages from plain values, and ``write_result_bag`` (a headless run as the
  plant node publishes it);
- ``pipe``: ``BagPipe``, a bag written by a child process, so that a real-time loop only copies bytes.
"""

from .format import STORAGES, TYPESTORE, BagError, bag_topic
from .reader import BagMessage, BagReader, TopicInfo, read_bag
from .result_bag import config_message, joint_state, stamp_of, vector3_stamped, write_result_bag
from .writer import BagWriter

__all__ = ["STORAGES", "TYPESTORE", "BagError", "BagMessage", "BagReader", "BagWriter", "TopicInfo",
           "bag_topic", "config_message", "joint_state", "read_bag", "stamp_of", "vector3_stamped", "write_result_bag"]
