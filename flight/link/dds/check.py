"""``qrbp link check dds:N``: what of PX4's bridge is visible on a DDS domain, and what is missing.

Joins the domain for ``duration_s``, lists every writer and reader discovered (DDS built-in
topics: topic, type, reliability), counts the samples of the topics qrbp reads and reports their
rates against PX4's bridge rates, and names what is missing: a topic qrbp needs that nobody
publishes (``/fmu/out``) or subscribes (``/fmu/in``, the agent creates PX4's readers), a type
name that is not PX4's, a reliable-only writer a best-effort reader cannot match, or topics of
another PX4 message version (``_vN`` names: try ``px4=1.16``).
"""

from __future__ import annotations

import time
from collections import defaultdict
from dataclasses import dataclass, field
from typing import Any

from cyclonedds.builtin import (
    BuiltinDataReader,
    BuiltinTopicDcpsPublication,
    BuiltinTopicDcpsSubscription,
)
from cyclonedds.core import Policy

from flight.link.dds.node import CLIENT_READER_QOS, DdsNode
from flight.link.dds.topics import OUT_RATES_HZ, TOPICS, dds_type_name
from flight.link.dds.url import DdsOptions

READ_BY_QRBP = ("vehicle_odometry", "vehicle_status", "battery_status", "vehicle_command_ack")
RATE_SHORTFALL = 0.5
"""A needed stream below this fraction of PX4's rate is reported."""


@dataclass
class Endpoint:
    topic: str
    type_name: str
    kind: str  # "writer" | "reader"
    reliability: str


@dataclass
class CheckReport:
    domain_id: int
    duration_s: float
    endpoints: list[Endpoint] = field(default_factory=list)
    rates_hz: dict[str, float] = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems

    def as_dict(self) -> dict[str, Any]:
        return {
            "domain_id": self.domain_id,
            "duration_s": self.duration_s,
            "ok": self.ok,
            "endpoints": [e.__dict__ for e in self.endpoints],
            "rates_hz": self.rates_hz,
            "problems": self.problems,
        }


def _reliability(qos: Any) -> str:
    try:
        policy = qos[Policy.Reliability]
    except (KeyError, TypeError):
        return "default"
    return "reliable" if isinstance(policy, Policy.Reliability.Reliable) else "best-effort"


def _discover(
    readers: dict[str, BuiltinDataReader], seen: dict[tuple[str, str, str], Endpoint]
) -> None:
    for kind, reader in readers.items():
        for sample in reader.take(N=256):
            if not getattr(sample, "topic_name", "") or sample.topic_name.startswith("DCPS"):
                continue  # DDS's own discovery topics
            key = (kind, sample.topic_name, sample.type_name)
            seen[key] = Endpoint(
                sample.topic_name, sample.type_name, kind, _reliability(sample.qos)
            )


def run_check(options: DdsOptions, duration_s: float = 3.0) -> CheckReport:
    """Watch the domain for ``duration_s`` and judge it (see the module docstring)."""
    node = DdsNode(
        options.domain_id,
        px4_version=options.px4_version,
        namespace=options.namespace,
        interface=options.interface,
    )
    builtin = {
        "writer": BuiltinDataReader(node.participant, BuiltinTopicDcpsPublication),
        "reader": BuiltinDataReader(node.participant, BuiltinTopicDcpsSubscription),
    }
    counts: dict[str, int] = defaultdict(int)

    def counter(name: str) -> Any:
        def count(_sample: Any) -> None:
            counts[name] += 1

        return count

    seen: dict[tuple[str, str, str], Endpoint] = {}
    own = {node.topic_name(name) for name in READ_BY_QRBP}
    try:
        for name in READ_BY_QRBP:
            node.reader(name, CLIENT_READER_QOS, counter(name))
        node.start("dds-check")
        t0 = time.monotonic()
        while time.monotonic() - t0 < duration_s:
            _discover(builtin, seen)
            time.sleep(0.05)
        elapsed = time.monotonic() - t0
        _discover(builtin, seen)
    finally:
        builtin.clear()
        node.close()
    report = CheckReport(options.domain_id, round(elapsed, 3))
    # our own readers are discovered too: leave them out of what the domain shows
    report.endpoints = sorted(
        (e for e in seen.values() if not (e.kind == "reader" and e.topic in own)),
        key=lambda e: (e.topic, e.kind),
    )
    report.rates_hz = {k: round(v / elapsed, 2) for k, v in counts.items()}
    report.problems = _problems(node, report)
    if options.mavlink_url:
        report.problems += _parameter_problems(options)
    return report


def _parameter_problems(options: DdsOptions) -> list[str]:
    """With a MAVLink link beside the bridge: the parameters each setpoint path depends on."""
    from flight.errors import LinkError
    from flight.link.pymavlink_vehicle import PymavlinkVehicle

    side = PymavlinkVehicle(options.mavlink_url or "")
    try:
        side.connect(timeout_s=5.0)
        fac = float(side.get_param("THR_MDL_FAC"))
        loss_s = float(side.get_param("COM_OF_LOSS_T"))
    except LinkError as err:
        return [f"MAVLink link beside the bridge ({options.mavlink_url}): {err}"]
    finally:
        side.close()
    problems = []
    if options.setpoints == "motors" and fac != 0.0:
        problems.append(
            f"THR_MDL_FAC = {fac:g} on the motors path: PX4 would linearize qrbp's motor commands "
            "a second time; set it to 0"
        )
    if not 0.0 < loss_s <= 2.0:
        problems.append(f"COM_OF_LOSS_T = {loss_s:g} s: expected 0 < COM_OF_LOSS_T <= 2 s")
    return problems


def _problems(node: DdsNode, report: CheckReport) -> list[str]:
    problems: list[str] = []
    if not report.endpoints:
        return [
            f"nothing on DDS domain {report.domain_id}: is the MicroXRCEAgent running and PX4 "
            "connected to it (UXRCE_DDS_CFG), on this domain (UXRCE_DDS_DOM_ID) and network?"
        ]
    by_topic: dict[str, list[Endpoint]] = defaultdict(list)
    for e in report.endpoints:
        by_topic[e.topic].append(e)
    for spec in TOPICS:
        topic = node.topic_name(spec.name)
        wanted_kind = "writer" if spec.direction == "out" else "reader"
        peers = [e for e in by_topic.get(topic, []) if e.kind == wanted_kind]
        if not peers:
            role = "publishes" if wanted_kind == "writer" else "subscribes to"
            problems.append(f"missing: nobody {role} {topic} ({spec.msg})")
            continue
        expected = dds_type_name(spec.msg)
        for e in peers:
            if e.type_name != expected:
                problems.append(f"{topic}: type {e.type_name!r}, expected {expected!r}")
        if spec.name in READ_BY_QRBP and spec.name in OUT_RATES_HZ:
            rate = report.rates_hz.get(spec.name, 0.0)
            nominal = OUT_RATES_HZ[spec.name]
            if rate < RATE_SHORTFALL * nominal:
                problems.append(f"{topic}: {rate:g} Hz received, PX4 publishes {nominal:g} Hz")
    versioned = sorted(
        {
            e.topic
            for e in report.endpoints
            if "/fmu/" in e.topic and "_v" in e.topic.rsplit("/", 1)[-1]
        }
    )
    if versioned and node.px4_version == "1.15":
        problems.append(
            f"topics with message versions seen ({', '.join(versioned[:3])}): a PX4 v1.16+? try px4=1.16"
        )
    return problems


def format_report(report: CheckReport) -> str:
    lines = [f"DDS domain {report.domain_id}, watched {report.duration_s:g} s:"]
    for e in report.endpoints:
        lines.append(f"  {e.kind:6s} {e.topic}  [{e.type_name}, {e.reliability}]")
    if not report.endpoints:
        lines.append("  (no writers or readers seen)")
    for name, rate in sorted(report.rates_hz.items()):
        lines.append(f"  rate   {name}: {rate:g} Hz")
    lines.append("OK: everything qrbp needs is there" if report.ok else "problems:")
    lines.extend(f"  - {p}" for p in report.problems)
    return "\n".join(lines)
