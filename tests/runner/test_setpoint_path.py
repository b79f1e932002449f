"""The flight says before arming when its maps do not match the setpoint path it flies
(docs/facts.md, "Thrust-and-torque and the thesis maps")."""

from __future__ import annotations

import pytest

from flight.runner.session import FlightRequest, prepare_flight
from flight.trajectory.profiles import get_profile

WARNING = "thrust-and-torque setpoints go through PX4's control allocation"


def warnings_for(url: str, controller: str | None = None) -> tuple[str, ...]:
    request = FlightRequest(
        trajectory=get_profile("hover"),
        trajectory_source={"profile": "hover"},
        vehicle_url=url,
        controller=controller,
    )
    return prepare_flight(request).warnings


@pytest.mark.parametrize("url", ["dds:0", "dds:3?ns=/px4_1", "dds:0?setpoints=thrust-torque"])
def test_thrust_and_torque_over_dds_with_the_thesis_maps_is_warned(url: str) -> None:
    found = [w for w in warnings_for(url) if WARNING in w]
    assert len(found) == 1 and url in found[0] and "--setpoints motors" in found[0]


@pytest.mark.parametrize("url", ["dds:0?setpoints=motors", "sim:", "udpin:127.0.0.1:14540"])
def test_paths_through_the_fitted_mixer_are_not_warned(url: str) -> None:
    assert not [w for w in warnings_for(url) if WARNING in w]


def test_a_controller_without_the_maps_is_not_warned() -> None:
    assert not [w for w in warnings_for("dds:0", controller="cascaded") if WARNING in w]
