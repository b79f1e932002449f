"""Options of a ``dds:`` link URL (pure parsing).

``dds:DOMAIN`` with ``?key=value`` options:

- ``ns=/px4_1``: topic namespace (several vehicles on one domain; PX4's ``UXRCE_DDS_NS``);
- ``setpoints=thrust-torque|motors``: the offboard path, ``thrust_and_torque``
  (VehicleThrustSetpoint + VehicleTorqueSetpoint, PX4's control allocator mixes) or
  ``direct_actuator`` (ActuatorMotors from qrbp's own mixer);
- ``px4=1.15|1.16``: message definitions and topic names of that PX4 release;
- ``iface=eth0``: the network interface (default: loopback only);
- ``mavlink=URL``: a MAVLink link beside the bridge for what v1.15's bridge does not carry
  (parameters, missions).
"""

from __future__ import annotations

from dataclasses import dataclass

from flight.errors import ConfigError
from flight.link.dds.topics import DEFAULT_PX4_VERSION, PX4_VERSIONS, normalize_namespace
from flight.link.urls import LinkUrl

SETPOINT_PATHS = ("thrust-torque", "motors")
KNOWN = ("ns", "setpoints", "px4", "iface", "mavlink")


@dataclass(frozen=True, slots=True)
class DdsOptions:
    domain_id: int
    namespace: str = ""
    setpoints: str = "thrust-torque"
    px4_version: str = DEFAULT_PX4_VERSION
    interface: str | None = None
    mavlink_url: str | None = None


def dds_options(url: LinkUrl) -> DdsOptions:
    """Options of a parsed ``dds:`` URL (raises :class:`ConfigError` naming the bad key)."""
    opts = dict(url.options)
    unknown = sorted(set(opts) - set(KNOWN))
    if unknown:
        raise ConfigError(
            f"link URL {url}: unknown option {unknown[0]!r}; expected {', '.join(KNOWN)}"
        )
    setpoints = opts.get("setpoints", "thrust-torque")
    if setpoints not in SETPOINT_PATHS:
        raise ConfigError(
            f"link URL {url}: setpoints={setpoints!r}, expected {' or '.join(SETPOINT_PATHS)}"
        )
    version = opts.get("px4", DEFAULT_PX4_VERSION)
    if version not in PX4_VERSIONS:
        raise ConfigError(f"link URL {url}: px4={version!r}, expected {' or '.join(PX4_VERSIONS)}")
    return DdsOptions(
        domain_id=url.port,
        namespace=normalize_namespace(opts.get("ns", "")),
        setpoints=setpoints,
        px4_version=version,
        interface=opts.get("iface") or None,
        mavlink_url=opts.get("mavlink") or None,
    )


def with_dds_options(
    url: str,
    *,
    setpoints: str | None = None,
    px4_version: str | None = None,
    interface: str | None = None,
) -> str:
    """``url`` with the command line's DDS options added (``--setpoints``, ``--px4-version``,
    ``--dds-interface``); they are refused on a non-``dds:`` URL."""
    from flight.link.urls import parse_url

    given = {"setpoints": setpoints, "px4": px4_version, "iface": interface}
    extra = {k: v for k, v in given.items() if v is not None}
    if not extra:
        return url
    parsed = parse_url(url)
    if parsed.scheme != "dds":
        flag = {"setpoints": "--setpoints", "px4": "--px4-version", "iface": "--dds-interface"}
        raise ConfigError(f"{flag[next(iter(extra))]}: applies to dds: links only, not {url!r}")
    options = {**parsed.options, **extra}
    out = str(LinkUrl("dds", port=parsed.port, options=options))
    dds_options(parse_url(out))  # validate the combination now, naming the bad value
    return out
