"""rosbag2 recording and reading without ROS: the ``rosbags`` library with the Jazzy typestore.

- ``BagWriter``: a rosbag2 bag (metadata version 9, MCAP by default or sqlite3) that takes CDR bytes, as
  ``rclpy.serialization.serialize_message`` gives them, or message objects of the Jazzy typestore.
  ``close()`` always writes ``metadata.yaml``, also when leaving its ``with`` block by an exception such
  as KeyboardInterrupt, so an interrupted recording is a complete, readable bag of what was written.
  A failing write (full disk, ...) is a one-line ``BagError``; sqlite3 bags are committed every
  ``SQLITE_COMMIT_PERIOD`` seconds, so a killed recording keeps all but its last second.
- ``write_result_bag``: a headless ``simulate()`` result written as the plant node publishes it, for
  tests and benchmarks that need bags without ROS.
- ``BagReader`` / ``read_bag``: streaming reading of selected topics; every failure to open or read a
  bag (missing, not a bag, corrupt) is a ``BagError`` whose one-line message names the path. A bag
  that was never closed (no metadata.yaml) is read as far as it is recoverable (``bag_repair``).
"""

from __future__ import annotations

import json
import os
import time
from contextlib import suppress
from pathlib import Path
from typing import TYPE_CHECKING, Any, Iterable, Iterator, Literal, NamedTuple

import numpy as np
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from . import interface as I
from . import layout as L
from . import messages as M
from .cdr import JointStateEncoder, Vector3StampedEncoder

if TYPE_CHECKING:
    from .results import SimResult

STORAGES = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}
BAG_VERSION: Literal[9] = 9  # rosbag2 metadata version of Jazzy
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)

# rmw's "infinite" duration, as rosbag2 Jazzy writes unset deadline / lifespan / lease durations
_INFINITE = QosTime(sec=9223372036, nsec=854775807)

SQLITE_COMMIT_PERIOD = 1.0  # [s] wall time between commits of a sqlite3 bag being written
# what a rosbag2 bag directory holds: --force replaces such a directory and nothing else
BAG_SUFFIXES = (".mcap", ".db3", ".db3-wal", ".db3-shm", ".db3-journal")


class BagError(Exception):
    """A bag cannot be written, opened or read; the message is one line naming the path."""


def qos(depth: int = 1000, *, reliable: bool = True, transient_local: bool = False) -> Qos:
    """An offered QoS profile as rosbag2 Jazzy records it (keep last ``depth``)."""
    return Qos(
        history=QosHistory.KEEP_LAST,
        depth=depth,
        reliability=QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
        durability=QosDurability.TRANSIENT_LOCAL if transient_local else QosDurability.VOLATILE,
        deadline=_INFINITE,
        lifespan=_INFINITE,
        liveliness=QosLiveliness.AUTOMATIC,
        liveliness_lease_duration=_INFINITE,
        avoid_ros_namespace_conventions=False,
    )


# the interface's QoS per topic (interface.py): lockstep topics reliable keep-last 1000, config latched
DEFAULT_QOS = {
    I.SENSOR: qos(1000), I.COMMAND: qos(1000), I.CONTACT: qos(1000), I.STATE: qos(1000),
    I.CONFIG: qos(1, transient_local=True), I.CLOCK: qos(1, reliable=False),
}


def interface_name(name: str) -> str:
    """The interface.py name of a bag topic: "/amb/contact" and "amb/contact" are both amb/contact."""
    bare = name.lstrip("/")
    for cand in (name, bare, "/" + bare):
        if cand in I.TYPES:
            return cand
    return name


def bag_topic(name: str) -> str:
    """The absolute topic name rosbag2 records for interface name ``name`` (no namespace)."""
    return name if name.startswith("/") else "/" + name


def cdr_length(data: bytes | memoryview, msgtype: str) -> int:
    """Length [bytes] of the CDR message at the start of ``data``, padded to 4.

    rclpy's ``serialize_message`` returns rmw's size estimate, which for some types (JointState with an
    empty sequence of doubles last) is 4 bytes longer than the message; rosbags rejects more than 3
    trailing bytes, so the writer cuts to this length."""
    msgdef = TYPESTORE.get_msgdef(msgtype)
    func = msgdef.deserialize_cdr_le if data[1] else msgdef.deserialize_cdr_be
    _, pos = func(data[4:], 0, msgdef.cls, TYPESTORE)
    return 4 + pos + (-pos) % 4


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def _reason(exc: BaseException) -> str:
    """The one-line cause of a failure: an OSError's strerror ("No space left on device"), else its text."""
    if isinstance(exc, OSError) and exc.strerror:
        return exc.strerror
    return _one_line(exc)


def check_replaceable(path: Path) -> list[Path]:
    """The entries of ``path`` if it is a rosbag2 bag that ``--force`` may replace: a real directory (not
    a symlink, not the working directory) holding only regular files named metadata.yaml or ending in
    BAG_SUFFIXES (a crashed bag without metadata.yaml included). Anything else is a BagError."""
    where = f"bag {str(path)!r}"
    allowed = "--force replaces only a rosbag2 bag directory (metadata.yaml, *.mcap, *.db3)"
    if path.is_symlink():
        raise BagError(f"{where} is a symbolic link: {allowed}")
    if not path.is_dir():
        raise BagError(f"{where} exists and is not a directory: {allowed}")
    if path.resolve() == Path.cwd().resolve():
        raise BagError(f"{where} is the working directory: {allowed}")
    entries = sorted(path.iterdir())
    for entry in entries:
        if entry.is_symlink() or not entry.is_file() or not (
                entry.name == "metadata.yaml" or entry.name.endswith(BAG_SUFFIXES)):
            raise BagError(f"{where} is not a rosbag2 bag (it holds {entry.name!r}): {allowed}")
    return entries


class BagWriter:
    """A rosbag2 bag being written. Use as a context manager, or call ``close()`` yourself.

    ``path`` is the bag directory; an existing path is refused (``BagError``) unless ``force``, which
    replaces it if it is a rosbag2 bag and refuses anything else (``check_replaceable``). ``storage`` is
    "mcap" (default) or "sqlite3".

    A write that fails (full disk or any other error of the storage) raises ``BagError("bag '<path>'
    write failed: No space left on device")``; later writes raise it again, and ``close()`` still closes
    the storage with what was written before. If even that fails, ``close()`` raises a BagError and the
    bag is left without metadata.yaml: ``amb analyze`` reads what is recoverable and ``amb bag reindex``
    completes it.
    """

    def __init__(self, path: str | Path, storage: str = "mcap", force: bool = False):
        self.path = Path(path)
        if storage not in STORAGES:
            raise BagError(f"bag {str(self.path)!r}: storage {storage!r} is not one of {', '.join(STORAGES)}")
        if self.path.exists() or self.path.is_symlink():
            if not force:
                raise BagError(f"bag {str(self.path)!r} exists already: not overwriting it without --force")
            for entry in check_replaceable(self.path):
                entry.unlink()
            self.path.rmdir()
        self.storage = storage
        self._writer = Writer(self.path, version=BAG_VERSION, storage_plugin=STORAGES[storage])
        try:
            self._writer.open()
        except Exception as exc:  # parent missing, permissions, ...
            raise BagError(f"bag {str(self.path)!r} cannot be created: {_one_line(exc)}") from None
        self._connections: dict[str, Any] = {}
        self._lengths: dict[tuple[str, int], int] = {}
        self._closed = False
        self.failure: str | None = None  # the reason of the first failed write
        self._sqlite = getattr(self._writer.storage, "conn", None) if storage == "sqlite3" else None
        self._commit_at = 0.0  # monotonic time [s] of the next sqlite3 commit (the first write commits)

    def _failed(self, exc: BaseException) -> BagError:
        self.failure = self.failure or _reason(exc)
        return BagError(f"bag {str(self.path)!r} write failed: {self.failure}")

    def topic(self, name: str, msgtype: str | None = None, offered_qos: Qos | None = None) -> None:
        """Register topic ``name`` (type from ``interface.TYPES`` unless given, "/amb/x" and "amb/x" alike;
        QoS from DEFAULT_QOS or reliable keep-last 10). Registering the same topic again does nothing."""
        if name in self._connections:
            return
        known = interface_name(name)
        if msgtype is None:
            if known not in I.TYPES:
                raise BagError(f"bag {str(self.path)!r}: no message type known for topic {name!r}")
            msgtype = I.TYPES[known]
        profile = offered_qos or DEFAULT_QOS.get(known, qos(10))
        if self.failure:
            raise BagError(f"bag {str(self.path)!r} write failed: {self.failure}")
        try:
            self._connections[name] = self._writer.add_connection(
                name, msgtype, typestore=TYPESTORE, serialization_format="cdr", offered_qos_profiles=[profile])
        except Exception as exc:
            raise self._failed(exc) from None

    def write(self, name: str, t_ns: int, data: bytes | memoryview) -> None:
        """Write one CDR-serialized message received at ``t_ns``; registers the topic on first use."""
        if self._closed:
            raise BagError(f"bag {str(self.path)!r} is closed")
        if self.failure:
            raise BagError(f"bag {str(self.path)!r} write failed: {self.failure}")
        conn = self._connections.get(name)
        if conn is None:
            self.topic(name)
            conn = self._connections[name]
        key = (name, len(data))
        n = self._lengths.get(key)
        if n is None:   # fixed-layout messages have one length: measured once per topic and size
            n = self._lengths[key] = cdr_length(data, conn.msgtype)
        try:
            self._writer.write(conn, int(t_ns), data[:n] if n < len(data) else data)
            if self._sqlite is not None and time.monotonic() >= self._commit_at:
                self._sqlite.commit()  # rosbags commits only at close: a killed recording would keep nothing
                self._commit_at = time.monotonic() + SQLITE_COMMIT_PERIOD
        except Exception as exc:
            raise self._failed(exc) from None

    def write_msg(self, name: str, t_ns: int, msg: Any) -> None:
        """Write a message object of the Jazzy typestore (serialized here)."""
        self.write(name, t_ns, TYPESTORE.serialize_cdr(msg, msg.__msgtype__))

    def close(self) -> None:
        """Finish the storage file and write metadata.yaml. Safe to call more than once.

        If that fails (a full disk), the storage is closed as it is and a BagError says so: the bag has
        no metadata.yaml then, and ``amb bag reindex`` completes it."""
        if self._closed:
            return
        self._closed = True
        try:
            self._writer.close()
        except Exception as exc:
            with suppress(Exception):  # the storage is closed as far as it can be; reindex recovers the rest
                self._writer.abort()
            raise BagError(f"bag {str(self.path)!r} close failed: {_reason(exc)}; what was written is "
                           f"recoverable with amb bag reindex {os.fspath(self.path)}") from None

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc) -> None:
        # close, not abort, on any exception (Ctrl-C included): what was written stays a readable bag
        self.close()


# ---------------------------------------------------------------------------------------------------
# message construction (Jazzy typestore classes)

_T = TYPESTORE.types
Time = _T["builtin_interfaces/msg/Time"]
Header = _T["std_msgs/msg/Header"]
Vector3 = _T["geometry_msgs/msg/Vector3"]
Vector3Stamped = _T["geometry_msgs/msg/Vector3Stamped"]
JointState = _T["sensor_msgs/msg/JointState"]
String = _T["std_msgs/msg/String"]
_EMPTY = np.zeros(0)


def header(t_ns: int, frame_id: str = I.FRAME_ID):
    sec, nsec = divmod(int(t_ns), 1_000_000_000)
    return Header(stamp=Time(sec=sec, nanosec=nsec), frame_id=frame_id)


def stamp_of(msg: Any) -> int:
    """Header stamp [ns] of a stamped message."""
    s = msg.header.stamp
    return s.sec * 1_000_000_000 + s.nanosec


def vector3_stamped(t_ns: int, x: float, y: float, z: float):
    return Vector3Stamped(header=header(t_ns), vector=Vector3(x=float(x), y=float(y), z=float(z)))


def joint_state(t_ns: int, names: Iterable[str], position, velocity):
    return JointState(header=header(t_ns), name=list(names), position=np.asarray(position, dtype=np.float64),
                      velocity=np.asarray(velocity, dtype=np.float64), effort=_EMPTY)


def config_message(cfg) -> Any:
    """amb/config: the JSON object of ``dict(cfg)``."""
    return String(data=json.dumps(dict(cfg)))


def write_result_bag(result: "SimResult", path: str | Path, storage: str = "mcap", force: bool = False,
                     state_decimation: int = 1) -> Path:
    """Write a headless run as the plant node publishes it; returns the bag path.

    Topics are recorded under absolute names ("/amb/state", ...), as ``ros2 bag record`` names them.
    Per tick k (log time and header stamp ``interface.stamp_ns(k, rate)``), with the node's fields
    (``messages``) encoded by ``cdr``: amb/sensor (x_r, y_r, messages.spin_angle; velocity nan, nan,
    Omega), amb/command, amb/state (every ``state_decimation``-th tick) and amb/contact (f_c, f_peak,
    contact share of row k). amb/config once, at stamp 0, before everything.

    amb/command stamped k is the command answering sample k, which the plant applies during tick
    k + controller.delay_samples: the record's held voltages v_cx, v_cy of row k + delay. The last
    ``delay`` commands were never applied in the run and are not in the record, so the bag holds
    ticks - delay command messages (the plant node, which receives them, records one per tick).
    """
    if int(state_decimation) != state_decimation or state_decimation < 1:
        raise BagError(f"bag {str(path)!r}: state_decimation = {state_decimation!r} must be an integer >= 1")
    cfg = result.cfg
    rate, omega = cfg["sim.rate_hz"], cfg["Omega"]
    delay = cfg["controller.delay_samples"]
    rows = result.rec.tolist()  # Python floats: the fields of a list row come 3x faster than of a numpy row
    n = len(rows)
    sensor, state = JointStateEncoder(I.SENSOR_JOINTS, I.FRAME_ID), JointStateEncoder(I.STATE_JOINTS, I.FRAME_ID)
    vector = Vector3StampedEncoder(I.FRAME_ID)
    CONFIG, SENSOR, COMMAND, STATE, CONTACT = map(bag_topic, (I.CONFIG, I.SENSOR, I.COMMAND, I.STATE, I.CONTACT))
    with BagWriter(path, storage=storage, force=force) as bag:
        for name in (CONFIG, SENSOR, COMMAND, STATE, CONTACT):
            bag.topic(name)
        bag.write_msg(CONFIG, 0, config_message(cfg))
        for k, row in enumerate(rows):
            ns = I.stamp_ns(k, rate)
            bag.write(SENSOR, ns, sensor.encode(ns, *M.sensor_fields(k, rate, omega, row[L.R_XR], row[L.R_YR])))
            if k + delay < n:
                bag.write(COMMAND, ns, vector.encode(ns, *M.command_fields(rows[k + delay])))
            if k % state_decimation == 0:
                bag.write(STATE, ns, state.encode(ns, *M.state_fields(row)))
            bag.write(CONTACT, ns, vector.encode(ns, *M.contact_fields(row)))
    return Path(path)


# ---------------------------------------------------------------------------------------------------
# reading


class TopicInfo(NamedTuple):
    """A topic of a bag: message type and the message count its metadata gives."""

    name: str
    msgtype: str
    msgcount: int


class BagMessage(NamedTuple):
    """One message read: topic name, receive time [ns] (rosbag2 timestamp) and the deserialized message."""

    topic: str
    log_time_ns: int
    msg: Any


class BagReader:
    """An open bag for streaming reads. ``path`` is a bag directory (or a single .mcap/.db3 file).

    A bag directory without metadata.yaml (a recording killed before it could close) is read from its
    storage file as far as it is recoverable (``bag_repair.open_unclosed``); ``warning`` then says how
    much was read, else it is None.
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        where = f"bag {str(self.path)!r}"
        if not self.path.exists():
            raise BagError(f"{where} does not exist")
        self.warning: str | None = None
        if self.path.is_dir() and not (self.path / "metadata.yaml").exists():
            from .bag_repair import open_unclosed

            self._reader, self.warning = open_unclosed(self.path)
        else:
            try:
                self._reader = Reader(self.path)
                self._reader.open()
            except Exception as exc:
                raise BagError(f"{where} cannot be read: {_one_line(exc)}") from None
        self.topics: dict[str, TopicInfo] = {}
        self._conns: dict[str, list] = {}
        for c in self._reader.connections:
            old = self.topics.get(c.topic)
            self.topics[c.topic] = TopicInfo(c.topic, c.msgtype, c.msgcount + (old.msgcount if old else 0))
            self._conns.setdefault(c.topic, []).append(c)

    def find(self, name: str) -> str | None:
        """The bag's topic for interface name ``name``: exact, with a leading "/", or the only topic
        ending in "/name" (a namespaced recording). None if absent or ambiguous."""
        if name in self.topics:
            return name
        bare = name.lstrip("/")
        for cand in (bare, "/" + bare):
            if cand in self.topics:
                return cand
        hits = [t for t in self.topics if t.endswith("/" + bare)]
        return hits[0] if len(hits) == 1 else None

    def messages(self, topics: Iterable[str] | None = None, raw: bool = False) -> Iterator[BagMessage]:
        """Messages of ``topics`` (bag topic names; all if None) in receive-time order, deserialized with
        the Jazzy typestore (or the CDR bytes if ``raw``)."""
        names = list(self.topics) if topics is None else list(topics)
        conns = [c for name in names for c in self._conns.get(name, [])]
        if not conns:
            return
        deser = TYPESTORE.deserialize_cdr
        try:
            for conn, ns, data in self._reader.messages(connections=conns):
                yield BagMessage(conn.topic, ns, data if raw else deser(data, conn.msgtype))
        except (KeyboardInterrupt, GeneratorExit):
            raise
        except Exception as exc:
            raise BagError(f"bag {str(self.path)!r} is corrupt: {_one_line(exc)}") from None

    def close(self) -> None:
        if self._reader.is_open:
            self._reader.close()

    def __enter__(self) -> "BagReader":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def read_bag(path: str | Path, topics: Iterable[str] | None = None, raw: bool = False) -> Iterator[BagMessage]:
    """Stream the messages of ``topics`` (all if None) from the bag at ``path``; see BagReader."""
    with BagReader(path) as bag:
        yield from bag.messages(topics, raw=raw)
