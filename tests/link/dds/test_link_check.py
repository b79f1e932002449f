"""``qrbp link check dds:N`` against the simulated PX4's bridge and against an empty domain."""

from __future__ import annotations

import json
import time

from flight.connect import open_vehicle
from qrbp.cli import main as qrbp_main

from .conftest import DdsSim


def test_link_check_sees_the_simulated_bridge(dds_sim: DdsSim, capsys) -> None:
    probe = open_vehicle(dds_sim.url())  # wait until the model runs (its first steps compile)
    probe.connect(timeout_s=10.0)
    deadline = time.monotonic() + 60.0
    while probe.latest() is None:
        assert time.monotonic() < deadline
        time.sleep(0.05)
    probe.close()
    code = qrbp_main(["link", "check", dds_sim.url(), "--duration", "2", "--json"])
    report = json.loads(capsys.readouterr().out)
    assert code == 0, report["problems"]
    writers = {e["topic"]: e for e in report["endpoints"] if e["kind"] == "writer"}
    readers = {e["topic"] for e in report["endpoints"] if e["kind"] == "reader"}
    odo = writers["rt/fmu/out/vehicle_odometry"]
    assert odo["type_name"] == "px4_msgs::msg::dds_::VehicleOdometry_"
    assert odo["reliability"] == "best-effort"  # PX4's writers: a ROS 2 sensor-data reader matches
    assert {"rt/fmu/in/actuator_motors", "rt/fmu/in/vehicle_command"} <= readers
    assert 60.0 <= report["rates_hz"]["vehicle_odometry"] <= 110.0
    assert 3.0 <= report["rates_hz"]["vehicle_status"] <= 6.5


def test_link_check_names_what_is_missing(dds_sim: DdsSim, capsys) -> None:
    """Looking for v1.16 names on a v1.15 vehicle: vehicle_status_v1 is missing, exit 1."""
    code = qrbp_main(["link", "check", dds_sim.url(px4="1.16"), "--duration", "1"])
    out = capsys.readouterr().out
    assert code == 1
    assert "missing: nobody publishes rt/fmu/out/vehicle_status_v1 (VehicleStatus)" in out
    assert "writer rt/fmu/out/vehicle_status  [px4_msgs::msg::dds_::VehicleStatus_" in out


def test_link_check_on_an_empty_domain_and_a_bad_url(domain: int, capsys) -> None:
    assert qrbp_main(["link", "check", f"dds:{domain}", "--duration", "0.5"]) == 1
    assert "is the MicroXRCEAgent running" in capsys.readouterr().out
    assert qrbp_main(["link", "check", "udpin:0.0.0.0:14540"]) == 2
    assert "inspects dds: links only" in capsys.readouterr().err


def test_link_check_reads_the_path_parameters_over_mavlink(dds_sim: DdsSim, capsys) -> None:
    side = f"udpout:127.0.0.1:{dds_sim.server.ports[0]}"
    url = dds_sim.url(setpoints="motors", mavlink=side)
    assert qrbp_main(["link", "check", url, "--duration", "1"]) == 1
    assert "THR_MDL_FAC = 0.3 on the motors path" in capsys.readouterr().out
    dds_sim.server.params.set("THR_MDL_FAC", 0.0)
    qrbp_main(["link", "check", url, "--duration", "1"])
    assert "THR_MDL_FAC" not in capsys.readouterr().out
