"""In real Chromium with the embedded simulated vehicle: the status strip on every tab, the default
trajectory, labelled profile parameters, flying in four clicks, and a run state that follows a
vehicle which disarmed itself."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest
from gcs_helpers import open_page, serving, wait_until

from groundstation.panels.app import GcsServer
from groundstation.services.station import Station, StationConfig

pytestmark = [pytest.mark.browser, pytest.mark.slow]

TABS = ("Vehicle", "Trajectory", "Control", "Logs")


@pytest.fixture(scope="module")
def gcs(tmp_path_factory: pytest.TempPathFactory) -> Iterator[GcsServer]:
    config = StationConfig(
        record_dir=tmp_path_factory.mktemp("flights"),
        record=False,
        controller="baseline",
        gain_set="default",
    )
    with serving(Station(config)) as server:
        yield server


@pytest.fixture(scope="module")
def page(browser: Any, gcs: GcsServer) -> Iterator[Any]:
    p = open_page(browser, gcs.url)
    try:
        yield p
    finally:
        p.close()


def strip(page: Any) -> str:
    return str(page.locator("p", has_text="E-STOP:").first.inner_text())


def run_line(page: Any) -> str:
    """The Control tab's status block (it starts with the run state)."""
    return str(page.locator("p", has_text="Next flight:").first.inner_text())


def test_status_strip_is_on_every_tab(page: Any, gcs: GcsServer) -> None:
    wait_until(
        lambda: "Link: ok" in strip(page), 20, lambda: f"the link in the strip: {strip(page)}"
    )
    for tab in TABS:
        page.get_by_role("tab", name=tab).click()
        text = strip(page)
        assert page.locator("p", has_text="E-STOP:").first.is_visible(), tab
        for part in (
            "Link: ok",
            "Armed: no",
            "Mode:",
            "Run state: NO RUN",
            "Battery:",
            "E-STOP: ready",
        ):
            assert part in text, (tab, part, text)
        assert " V " in text, text  # the battery voltage of the simulated 6S pack


def test_default_trajectory_and_labelled_parameters(page: Any, gcs: GcsServer) -> None:
    page.get_by_role("tab", name="Control").click()
    wait_until(lambda: "Next flight: hover" in run_line(page), 10, lambda: run_line(page))
    page.get_by_role("tab", name="Trajectory").click()
    page.get_by_text("Selected for flight: hover").wait_for(timeout=10_000)
    for label, value in (("Altitude (m)", "1"), ("Climb rate (m/s)", "0.5"), ("Hold (s)", "10")):
        assert page.get_by_label(label).input_value() == value, label
    assert page.get_by_label("altitude_m").count() == 0


def test_fly_in_four_clicks_after_taking_control(page: Any, gcs: GcsServer) -> None:
    host = gcs.station.host
    page.get_by_role("button", name="Take control").click()
    page.get_by_text("You hold control.").wait_for(timeout=10_000)
    wait_until(lambda: host.arm_check().ok, 20, lambda: f"arming allowed: {host.arm_check()}")
    clicks = [
        page.get_by_role("tab", name="Control"),
        page.get_by_role("button", name="Arm…"),
        page.get_by_role("button", name="Confirm: ARM"),
    ]
    for target in clicks:
        target.click()
    wait_until(lambda: gcs.station.connection.health().armed, 20, "the vehicle to arm")
    wait_until(lambda: "Run: ARMED" in run_line(page), 10, lambda: run_line(page))
    page.get_by_role("button", name="Start").click()  # the fourth click
    wait_until(
        lambda: host.status().state in ("RUNNING", "DISARMED", "ABORTED"),
        20,
        lambda: f"the runner to fly: {host.status()}",
    )
    assert host.status().state == "RUNNING", host.status().reason
    wait_until(lambda: "Run state: RUNNING" in strip(page), 10, lambda: strip(page))
    page.get_by_role("button", name="Land").click()
    wait_until(
        lambda: host.status().state in ("DISARMED", "ABORTED"),
        60,
        lambda: f"landed: {host.status()}",
    )
    # how the flight ends is the runner's (a starved loop aborts it: the runner's own process is
    # the remedy); whichever way, it ends disarmed
    assert not gcs.station.connection.health().armed, host.status()


def test_run_state_follows_a_vehicle_that_disarmed_itself(page: Any, gcs: GcsServer) -> None:
    """Armed, Start not pressed: the vehicle disarms itself; the page leaves "Run: ARMED" and
    a new Arm is accepted."""
    host = gcs.station.host
    vehicle = gcs.station.connection.vehicle
    vehicle.set_param("COM_DISARM_PRFLT", 3.0)  # PX4's default is 10 s: a shorter test
    try:
        if page.get_by_role("button", name="Take control").is_visible():
            page.get_by_role("button", name="Take control").click()
        page.get_by_text("You hold control.").wait_for(timeout=10_000)
        page.get_by_role("tab", name="Control").click()
        for attempt in range(2):
            wait_until(
                lambda: host.arm_check().ok, 20, lambda: f"arming allowed: {host.arm_check()}"
            )
            page.get_by_role("button", name="Arm…").click()
            page.get_by_text("Arm the vehicle?").wait_for()
            assert page.get_by_text("Cannot arm:").count() == 0, host.arm_check()
            page.get_by_role("button", name="Confirm: ARM").click()
            wait_until(lambda: "Run: ARMED" in run_line(page), 20, lambda: run_line(page))
            wait_until(lambda: "Armed: ARMED" in strip(page), 10, lambda: strip(page))
            if attempt == 1:
                break
            wait_until(
                lambda: "Run: ARMED" not in run_line(page),
                20,
                lambda: f"the page to leave ARMED: {run_line(page)}",
            )
            assert "disarmed itself" in run_line(page), run_line(page)
            wait_until(lambda: "Armed: no" in strip(page), 10, lambda: strip(page))
        assert gcs.station.connection.health().armed  # the second Arm was accepted
    finally:
        page.get_by_role("button", name="Stop", exact=True).click()
        wait_until(lambda: not gcs.station.connection.health().armed, 10, "disarmed after Stop")
        vehicle.set_param("COM_DISARM_PRFLT", 10.0)
