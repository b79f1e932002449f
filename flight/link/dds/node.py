"""One DDS participant speaking PX4's bridge topics: configuration, QoS, writers, a receive thread.

Network: by default every participant is confined to loopback (127.0.0.1, unicast discovery to
127.0.0.1 only, no multicast: ``lo`` has no multicast flag here and multicast would leave the
machine), so tests and the simulated vehicle never talk to the network. Naming an interface
(``--dds-interface eth0``) uses it with DDS's standard multicast discovery, as the
MicroXRCEAgent on a companion computer does. The configuration is per domain and process
(cyclonedds' rule), so two nodes of one process on one domain must agree on it.

QoS as PX4's ROS 2 guide gives it (``docs/facts.md``, PX4 v1.15 over uXRCE-DDS): PX4's writers
(``/fmu/out``) are best effort, transient local, keep last; its readers (``/fmu/in``) best
effort, volatile, keep last. A reader of ``/fmu/out`` must be best effort (a reliable reader does
not match a best-effort writer).
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from cyclonedds.core import (
    DDSException,
    GuardCondition,
    Policy,
    Qos,
    ReadCondition,
    SampleState,
    ViewState,
    WaitSet,
)
from cyclonedds.core import InstanceState as _InstanceState
from cyclonedds.domain import Domain, DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

from flight.errors import ConfigError, LinkError
from flight.link.dds.topics import DEFAULT_PX4_VERSION, TOPIC_BY_NAME, dds_topic
from flight.link.dds.types import message_type

MAX_PARTICIPANTS = 40
"""Participants per domain on one host with loopback unicast discovery (ports are per index)."""

PX4_WRITER_QOS = Qos(
    Policy.Reliability.BestEffort, Policy.Durability.TransientLocal, Policy.History.KeepLast(1)
)
PX4_READER_QOS = Qos(
    Policy.Reliability.BestEffort, Policy.Durability.Volatile, Policy.History.KeepLast(8)
)
CLIENT_READER_QOS = Qos(
    Policy.Reliability.BestEffort, Policy.Durability.Volatile, Policy.History.KeepLast(8)
)
CLIENT_STREAM_QOS = Qos(
    Policy.Reliability.BestEffort, Policy.Durability.Volatile, Policy.History.KeepLast(1)
)
CLIENT_COMMAND_QOS = Qos(
    Policy.Reliability.Reliable(duration(milliseconds=100)),
    Policy.Durability.Volatile,
    Policy.History.KeepLast(10),
)
"""Commands reliable like a ROS 2 default publisher (PX4's best-effort reader still matches)."""


def domain_config(interface: str | None) -> str:
    """The cyclonedds XML for loopback (``interface`` None) or a named interface."""
    if interface is None:
        return (
            "<CycloneDDS><Domain id='any'><General>"
            "<Interfaces><NetworkInterface address='127.0.0.1'/></Interfaces>"
            "<AllowMulticast>false</AllowMulticast></General>"
            "<Discovery><ParticipantIndex>auto</ParticipantIndex>"
            f"<MaxAutoParticipantIndex>{MAX_PARTICIPANTS}</MaxAutoParticipantIndex>"
            "<Peers><Peer address='127.0.0.1'/></Peers></Discovery>"
            "</Domain></CycloneDDS>"
        )
    if not interface.replace("-", "").replace(".", "").replace("_", "").isalnum():
        raise ConfigError(f"DDS interface {interface!r}: expected an interface name like eth0")
    return (
        "<CycloneDDS><Domain id='any'><General>"
        f"<Interfaces><NetworkInterface name='{interface}'/></Interfaces>"
        "</General></Domain></CycloneDDS>"
    )


@dataclass
class _DomainUse:
    domain: Domain
    interface: str | None
    users: int


_DOMAINS: dict[int, _DomainUse] = {}
_DOMAINS_LOCK = threading.Lock()


def _acquire_domain(domain_id: int, interface: str | None) -> None:
    if not 0 <= domain_id <= 232:
        raise ConfigError(f"DDS domain {domain_id}: expected 0..232")
    with _DOMAINS_LOCK:
        use = _DOMAINS.get(domain_id)
        if use is None:
            try:
                use = _DomainUse(Domain(domain_id, domain_config(interface)), interface, 0)
            except DDSException as err:
                raise LinkError(f"DDS domain {domain_id}: cannot start ({err})") from err
            _DOMAINS[domain_id] = use
        elif use.interface != interface:
            where = use.interface or "loopback"
            raise ConfigError(
                f"DDS domain {domain_id} already runs on {where} in this process; "
                f"cannot also use {interface or 'loopback'}"
            )
        use.users += 1


def _release_domain(domain_id: int) -> None:
    with _DOMAINS_LOCK:
        use = _DOMAINS.get(domain_id)
        if use is None:
            return
        use.users -= 1
        if use.users <= 0:
            del _DOMAINS[domain_id]
            del use  # the Domain entity closes when its last reference goes


class DdsNode:
    """A participant on ``domain_id`` with writers and readers of bridge topics.

    ``reader(name, qos, callback)`` calls ``callback(sample)`` on the node's receive thread for
    every sample; samples that fail to decode and callbacks that raise are counted in
    ``bad_samples`` / ``callback_errors`` and never stop the thread.
    """

    def __init__(
        self,
        domain_id: int,
        *,
        px4_version: str = DEFAULT_PX4_VERSION,
        namespace: str = "",
        interface: str | None = None,
    ) -> None:
        self.domain_id = int(domain_id)
        self.px4_version = px4_version
        self.namespace = namespace
        self.interface = interface
        _acquire_domain(self.domain_id, interface)
        try:
            self.participant = DomainParticipant(self.domain_id)
        except DDSException as err:
            _release_domain(self.domain_id)
            raise LinkError(f"DDS domain {domain_id}: no participant ({err})") from err
        self._topics: dict[str, Topic] = {}
        self._readers: list[tuple[DataReader, Callable[[Any], None]]] = []
        self._waitset = WaitSet(self.participant)
        self._wake = GuardCondition(self.participant)
        self._waitset.attach(self._wake)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.bad_samples = 0
        self.callback_errors = 0
        self.last_error: Exception | None = None
        self._closed = False

    def topic_name(self, name: str) -> str:
        return dds_topic(name, self.px4_version, self.namespace)

    def _topic(self, name: str) -> Topic:
        if name not in self._topics:
            spec = TOPIC_BY_NAME[name]
            cls = message_type(spec.msg, self.px4_version)
            self._topics[name] = Topic(self.participant, self.topic_name(name), cls)
        return self._topics[name]

    def writer(self, name: str, qos: Qos) -> DataWriter:
        return DataWriter(self.participant, self._topic(name), qos=qos)

    def reader(self, name: str, qos: Qos, callback: Callable[[Any], None]) -> DataReader:
        if self._thread is not None:
            raise LinkError("DDS node: add readers before start()")
        reader = DataReader(self.participant, self._topic(name), qos=qos)
        mask = SampleState.Any | ViewState.Any | _InstanceState.Any
        self._waitset.attach(ReadCondition(reader, mask))
        self._readers.append((reader, callback))
        return reader

    def start(self, thread_name: str = "dds-rx") -> None:
        self._thread = threading.Thread(target=self._receive, daemon=True, name=thread_name)
        self._thread.start()

    def _receive(self) -> None:
        while not self._stop.is_set():
            self._waitset.wait(duration(milliseconds=100))
            for reader, callback in self._readers:
                self._drain(reader, callback)

    def _drain(self, reader: DataReader, callback: Callable[[Any], None]) -> None:
        while True:
            try:
                samples = reader.take(N=32)
            except Exception as err:  # noqa: BLE001 - a sample that does not decode is dropped
                self.bad_samples += 1
                self.last_error = err
                return
            if not samples:
                return
            for sample in samples:
                try:
                    callback(sample)
                except Exception as err:  # noqa: BLE001 - a bad sample must not stop the link
                    self.callback_errors += 1
                    self.last_error = err

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._stop.set()
        self._wake.set(True)
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self._readers = []
        self._topics = {}
        self._waitset = None  # type: ignore[assignment]
        self._wake = None  # type: ignore[assignment]
        self.participant = None  # type: ignore[assignment]
        _release_domain(self.domain_id)
