"""The Actuators tab in real headless Chromium against the embedded simulated vehicle: the test
times out by itself on a stand, is refused in free flight, and with two browsers only the holder
of control can start it while the other can stop it."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pytest
from gcs_helpers import open_page, serving, wait_until

from groundstation.panels.app import GcsServer
from groundstation.services.station import Station, StationConfig

pytestmark = [pytest.mark.browser, pytest.mark.slow]


@pytest.fixture(scope="module")
def gcs(tmp_path_factory: pytest.TempPathFactory) -> Iterator[GcsServer]:
    station = Station(StationConfig(record_dir=tmp_path_factory.mktemp("flights"), stand="thrust"))
    # a longer limit than the default 3 s, so a watcher's click on this loaded machine still
    # lands while the test runs (the page's duration field takes its maximum from the service)
    station.actuator_test.max_duration_s = 30.0
    with serving(station) as server:
        yield server


def actuators_page(browser: Any, gcs: GcsServer) -> Any:
    p = open_page(browser, gcs.url, height=900)
    p.get_by_role("tab", name="Actuators").click()
    return p


@pytest.fixture(scope="module")
def page(browser: Any, gcs: GcsServer) -> Iterator[Any]:
    p = actuators_page(browser, gcs)
    p.get_by_role("button", name="Take control").click()
    p.get_by_text("You hold control.").wait_for()
    p.get_by_label("Propellers are off").check()
    try:
        yield p
    finally:
        p.close()


def outputs(gcs: GcsServer) -> np.ndarray:
    server = gcs.station.connection.server
    with server.lock:
        return np.asarray(server.simulator.motor_outputs(), dtype=float)


def motor_test_running(gcs: GcsServer) -> bool:
    return gcs.station.connection.server._motor_test is not None


def panel_text(gcs: GcsServer) -> Callable[[], str]:
    """What the Actuators tabs show (for a failure message)."""

    def text() -> str:
        return "; ".join(
            f"#{cid}: {ui.tools.actuators.state.content} / {ui.tools.actuators.status.text.content}"
            for cid, ui in gcs.clients().items()
        )

    return text


class OutputLog:
    """ACTUATOR_OUTPUT_STATUS as received by the station's link: (receive time, outputs)."""

    def __init__(self, vehicle: Any) -> None:
        self.samples: list[tuple[float, np.ndarray]] = []
        self.stop = vehicle.add_message_listener(self._on)

    def _on(self, msg: Any) -> None:
        if msg.get_type() == "ACTUATOR_OUTPUT_STATUS":
            self.samples.append((time.monotonic(), np.array(msg.actuator[:4], dtype=float)))

    def span_s(self, predicate: Callable[[np.ndarray], bool]) -> float:
        times = [t for t, out in self.samples if predicate(out)]
        return times[-1] - times[0] if times else 0.0


def test_actuator_test_times_out_on_a_stand(page: Any, gcs: GcsServer) -> None:
    page.get_by_text("On: stand thrust.").wait_for()
    wait_until(
        lambda: all(ui.tools.actuators.props_off.value for ui in gcs.clients().values()),
        10,
        "the propellers-off confirmation at the server",
    )
    log = OutputLog(gcs.station.connection.vehicle)
    service = gcs.station.actuator_test
    try:
        page.get_by_role("button", name="Start actuator test").click()
        page.get_by_text("Actuator test: Idle. Timed out after 1 s; motors stopped.").wait_for()
        wait_until(lambda: not motor_test_running(gcs), 5, "the vehicle's test ended")
        time.sleep(0.3)
    finally:
        log.stop()
    assert service.status().last == "Timed out after 1 s; motors stopped."
    # on the link: motor 1 alone at 0.1 for about the 1 s asked (streamed at 10 Hz)
    spun = log.span_s(lambda out: abs(out[0] - 0.1) < 1e-3 and out[1] == 0.0)
    assert 0.7 <= spun <= 1.5, spun
    assert log.samples[-1][1][0] == 0.0


def test_only_the_holder_starts_and_anyone_stops(browser: Any, page: Any, gcs: GcsServer) -> None:
    second = actuators_page(browser, gcs)
    try:
        holder = gcs.station.session.state().holder
        second_id = next(cid for cid in gcs.clients() if cid != holder)
        second.get_by_text("holds control; you are watching").wait_for()
        second.get_by_label("Propellers are off").check()
        second.get_by_role("button", name="Start actuator test").click()
        second.get_by_text(
            f"Refused: 'actuator test' refused: browser #{holder} holds control; you are watching"
        ).wait_for()
        assert not motor_test_running(gcs)

        # the holder starts a 30 s test of all motors; the watcher stops it
        page.get_by_label("Motor", exact=True).click()
        page.get_by_role("option", name="all").click()
        wait_until(
            lambda: gcs.clients()[holder].tools.actuators.motor.value == "all", 10, "motor: all"
        )
        duration = page.get_by_label("Duration (s)")
        duration.fill("30")
        duration.press("Enter")
        wait_until(lambda: gcs.clients()[holder].tools.actuators.duration.value == 30.0, 10, "30 s")
        page.get_by_role("button", name="Start actuator test").click()
        service = gcs.station.actuator_test
        wait_until(lambda: service.status().running, 20, panel_text(gcs))
        second.get_by_role("button", name="Stop actuator test").click()
        wait_until(lambda: not motor_test_running(gcs), 5, "the vehicle's test stopped")
        # stopped by the watcher, not timed out: a stop after the timeout records nothing
        assert service.status().last == f"Stopped by browser #{second_id}.", panel_text(gcs)()
        page.get_by_text(f"Actuator test: Idle. Stopped by browser #{second_id}.").wait_for()
        second.get_by_text(f"Actuator test: Idle. Stopped by browser #{second_id}.").wait_for()
    finally:
        second.close()


def test_actuator_test_refused_in_free_flight(page: Any, gcs: GcsServer) -> None:
    gcs.station.connection.start_simulated(stand="free")
    try:
        page.get_by_text("On: free flight: the test is refused.").wait_for()
        page.get_by_role("button", name="Start actuator test").click()
        page.get_by_text(
            "Refused: 'actuator test' refused: the vehicle is in free flight (stand: free)"
        ).wait_for()
        time.sleep(0.5)
        assert not motor_test_running(gcs)
        assert not gcs.station.actuator_test.status().running
    finally:
        gcs.station.connection.start_simulated(stand="thrust")
