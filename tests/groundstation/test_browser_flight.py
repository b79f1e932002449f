"""End to end in headless Chromium with the embedded simulated vehicle: fly hover, emergency stop."""

from __future__ import annotations

import io
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from gcs_helpers import page_in_control, serving, wait_until

from groundstation.panels.app import GcsServer
from groundstation.services.station import Station, StationConfig

pytestmark = [pytest.mark.browser, pytest.mark.slow]

PLOT_CLIP = {"x": 830, "y": 330, "width": 440, "height": 220}  # the z chart (Fig. 5.1 middle)


@pytest.fixture(scope="module")
def gcs(tmp_path_factory: pytest.TempPathFactory) -> Iterator[GcsServer]:
    config = StationConfig(
        record_dir=tmp_path_factory.mktemp("flights"), controller="baseline", gain_set="default"
    )
    with serving(Station(config)) as server:
        yield server


@pytest.fixture(scope="module")
def page(browser: Any, gcs: GcsServer) -> Iterator[Any]:
    with page_in_control(browser, gcs.url) as p:
        yield p


def gray(png: bytes) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("L"), dtype=float)


def select_short_hover(page: Any, gcs: GcsServer) -> None:
    page.get_by_role("tab", name="Trajectory").click()
    page.get_by_label("Hold (s)").fill("1")
    page.get_by_label("Hold (s)").press("Enter")
    wait_until(lambda: page.get_by_label("Hold (s)").input_value() == "1", 10, "hold_s = 1")
    n = len(gcs.station.store.entries())
    page.get_by_role("button", name="Add profile").click()
    wait_until(lambda: len(gcs.station.store.entries()) == n + 1, 15, "the profile")
    added = gcs.station.store.entries()[-1]
    page.get_by_role("button", name="Use for flight").click()
    store = gcs.station.store
    wait_until(lambda: store.selected is added, 15, "the selection")  # not the default
    assert store.selected is not None and store.selected.params["hold_s"] == 1.0


def arm_and_start(page: Any, gcs: GcsServer) -> None:
    wait_until(
        lambda: gcs.station.host.arm_check().ok,
        20,
        lambda: f"arming allowed: {gcs.station.host.arm_check()}",
    )
    page.get_by_role("tab", name="Control").click()
    page.get_by_role("button", name="Arm…").click()
    page.get_by_text("Arm the vehicle?").wait_for()
    assert page.get_by_text("Cannot arm:").count() == 0, gcs.station.host.arm_check()
    page.get_by_role("button", name="Confirm: ARM").click()
    wait_until(
        lambda: gcs.station.connection.health().armed,
        20,
        lambda: (
            f"the vehicle to arm; notices: {[(n.title, n.body) for n in gcs.station.notices.recent(3)]}"
        ),
    )
    page.get_by_role("button", name="Start").click()
    host = gcs.station.host
    wait_until(
        lambda: host.status().state in ("RUNNING", "DISARMED", "ABORTED"),
        20,
        lambda: f"the runner to fly: {host.status()}",
    )
    assert host.status().state == "RUNNING", host.status().reason


def test_hover_flown_while_the_plots_update(page: Any, gcs: GcsServer, tmp_path: Path) -> None:
    select_short_hover(page, gcs)
    before = gray(page.screenshot(clip=PLOT_CLIP))
    arm_and_start(page, gcs)
    wait_until(lambda: gcs.station.connection.latest().est.pos_ned_m[2] < -0.5, 20, "the climb")
    during = page.screenshot(clip=PLOT_CLIP)
    (tmp_path / "plots_during.png").write_bytes(during)
    # the z chart changed while flying (the climb is drawn)
    assert np.mean(np.abs(gray(during) - before)) > 1.0
    wait_until(
        lambda: gcs.station.host.status().state in ("DISARMED", "ABORTED"), 40, "the landing"
    )
    assert gcs.station.host.status().state == "DISARMED", gcs.station.host.status().reason
    page.get_by_text("Run: DISARMED").wait_for()
    assert not gcs.station.connection.health().armed
    series = gcs.station.history.series(None, 5000)
    meas_z, cmd_z = series.channel("z")
    assert np.nanmin(cmd_z) == pytest.approx(-1.0, abs=0.02) and meas_z.min() < -0.8


def test_emergency_stop_disarms(page: Any, gcs: GcsServer) -> None:
    select_short_hover(page, gcs)
    arm_and_start(page, gcs)
    wait_until(lambda: gcs.station.connection.latest().est.pos_ned_m[2] < -0.2, 20, "lift-off")
    page.get_by_role("button", name="EMERGENCY STOP").click()
    wait_until(lambda: not gcs.station.connection.health().armed, 10, "the vehicle to disarm")
    wait_until(
        lambda: gcs.station.host.status().state == "ABORTED",
        10,
        lambda: f"the runner to abort: {gcs.station.host.status()}",
    )
    page.get_by_text("Run: ABORTED").wait_for()
    page.get_by_text("vehicle force-disarmed").first.wait_for()


def test_logs_panel_opens_the_recorded_flight(page: Any, gcs: GcsServer) -> None:
    wait_until(lambda: gcs.station.recording.last_path, 20, "a recorded flight")
    page.get_by_role("tab", name="Logs").click()
    page.get_by_role("button", name="Open recorded flight").click()
    page.get_by_text("mcap,").first.wait_for()  # "<file>: mcap, N s"
    page.get_by_role("button", name="Whole log").click()
    page.get_by_text("samples in the window").wait_for()
    text = page.get_by_text("samples in the window").inner_text()
    assert "peaks kept" in text
