"""End to end in real headless Chromium: the page, the 3D scene, uploads, control ownership, flights."""

from __future__ import annotations

import io
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from gcs_helpers import open_page, serving, take_control, wait_until

from groundstation.panels.app import GcsServer
from groundstation.services.station import Station, StationConfig

pytestmark = pytest.mark.browser


@pytest.fixture(scope="module")
def gcs(tmp_path_factory: pytest.TempPathFactory) -> Iterator[GcsServer]:
    """A ground station without a vehicle (uploads, ownership, rendering)."""
    station = Station(StationConfig(record_dir=tmp_path_factory.mktemp("flights")))
    with serving(station, vehicle=False) as server:
        yield server


@pytest.fixture(scope="module")
def page(browser: Any, gcs: GcsServer) -> Iterator[Any]:
    """One browser tab reused by the tests of this module (each page load costs seconds)."""
    p = open_page(browser, gcs.url)
    try:
        yield p
    finally:
        p.close()


def release_if_held(page: Any) -> None:
    button = page.get_by_role("button", name="Release control")
    if button.is_visible():
        button.click()
        page.get_by_role("button", name="Take control").wait_for()


def open_tab(page: Any, name: str) -> None:
    page.get_by_role("tab", name=name).click()


def upload(page: Any, name: str, content: bytes) -> None:
    open_tab(page, "Trajectory")
    with page.expect_file_chooser() as chooser:
        page.get_by_role("button", name="Upload trajectory file").click()
    chooser.value.set_files(
        files=[{"name": name, "mimeType": "application/octet-stream", "buffer": content}]
    )


def pixel_std(png: bytes) -> float:
    from PIL import Image

    img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=float)
    return float(img.std())


def test_page_loads_and_scene_renders(page: Any, gcs: GcsServer, tmp_path: Path) -> None:
    # the 3D viewport sits between the docked control panel (left) and the plots (right)
    clip = {"x": 420, "y": 150, "width": 360, "height": 500}
    shot = wait_until(
        lambda: (s := page.screenshot(clip=clip)) and pixel_std(s) > 8.0 and s,
        90.0,
        "a rendered scene (grid and vehicle)",
    )
    (tmp_path / "scene.png").write_bytes(shot)
    assert pixel_std(shot) > 8.0
    # the plots panel (Fig. 5.1 layout); it may draw after the scene, so wait for it
    page.get_by_text("x north (m)").wait_for(timeout=30_000)
    assert page.get_by_text("x north (m)").count() == 1
    assert page.get_by_text("Nobody holds control").count() == 1
    # the share button is hidden; a share request from the page would be refused server-side
    assert page.get_by_role("button", name="Share").count() == 0


def choose(page: Any, label: str, option: str) -> None:
    """Pick ``option`` in viser's dropdown ``label`` (a Mantine combobox, not a <select>)."""
    page.get_by_label(label).click()
    page.get_by_role("option", name=option).click()


def test_figure_selector_shows_one_figure_at_a_time(page: Any, gcs: GcsServer) -> None:
    page.get_by_text("x north (m)").wait_for(timeout=30_000)
    assert page.get_by_text("φ roll (deg)").count() == 0  # the lateral charts are not in the page
    choose(page, "Figure", "Lateral (Fig. 5.2/5.4)")
    page.get_by_text("φ roll (deg)").wait_for(timeout=10_000)
    assert page.get_by_text("y east (m)").count() == 1
    assert page.get_by_text("x north (m)").count() == 0
    ui = next(iter(gcs.clients().values()))
    assert [c.channel for c in ui.plots.charts] == ["y", "roll", "yaw"]
    choose(page, "Figure", "Longitudinal (Fig. 5.1/5.3)")
    page.get_by_text("x north (m)").wait_for(timeout=10_000)


def test_upload_through_the_widget(page: Any, gcs: GcsServer, data_dir: Path) -> None:
    try:
        take_control(page)
        data = (data_dir / "acsl_trajectories/takeoff_1meter.json").read_bytes()
        before = len(gcs.station.store.entries())
        upload(page, "takeoff_1meter.json", data)
        wait_until(
            lambda: len(gcs.station.store.entries()) == before + 1, 10, "the upload to arrive"
        )
        entry = gcs.station.store.entries()[-1]
        assert entry.name == "takeoff_1meter.json" and entry.trajectory.duration_s == pytest.approx(
            4.0
        )
        page.get_by_text("4.0 s, up to 1.00 m high").first.wait_for(timeout=10_000)
        page.get_by_role("button", name="Use for flight").click()
        store = gcs.station.store
        wait_until(lambda: store.selected is entry, 10, "selection")  # not the default
        page.get_by_text("Selected for flight: takeoff_1meter.json").wait_for(timeout=10_000)
    finally:
        release_if_held(page)


def test_malformed_upload_shows_the_error_in_the_page(page: Any, gcs: GcsServer) -> None:
    try:
        take_control(page)
        before = len(gcs.station.store.entries())
        upload(page, "bad.csv", b"# frame: NED\nt_s,x_m,y_m,z_m\n0,0,0,0\n1,0,oops,0\n")
        page.get_by_text(
            "Error: bad.csv: line 4: field 'y_m' = 'oops'; expected a finite number"
        ).wait_for(timeout=10_000)
        assert len(gcs.station.store.entries()) == before
    finally:
        release_if_held(page)


def test_second_browser_cannot_act_without_taking_control(
    browser: Any, page: Any, gcs: GcsServer
) -> None:
    first = page
    second = open_page(browser, gcs.url)
    try:
        take_control(first)
        second.get_by_text("holds control; you are watching").wait_for(timeout=10_000)
        n = len(gcs.station.store.entries())
        open_tab(second, "Trajectory")
        second.get_by_role("button", name="Add profile").click()
        second.get_by_text("'add profile' refused: browser #").first.wait_for(timeout=10_000)
        assert len(gcs.station.store.entries()) == n
        second.get_by_role("button", name="Take control").click()
        second.get_by_text("must release control before").first.wait_for(timeout=10_000)
        # after the holder releases, the second browser takes control and acts
        first.get_by_role("button", name="Release control").click()
        wait_until(lambda: gcs.station.session.state().holder is None, 10, "release")
        take_control(second)
        second.get_by_role("button", name="Add profile").click()
        wait_until(lambda: len(gcs.station.store.entries()) == n + 1, 10, "the profile to be added")
        assert gcs.station.store.entries()[-1].name.startswith("hover")
        second.get_by_role("button", name="Release control").click()
    finally:
        release_if_held(first)
        second.close()


def test_share_link_is_refused(gcs: GcsServer) -> None:
    from viser import _messages

    handlers = gcs.server._websock_server._incoming_handlers[_messages.ShareUrlRequest]
    assert handlers == [gcs._refuse_share]  # viser's own tunnel handler is gone
    assert gcs.server.request_share_url() is None


def test_access_token_is_asked_per_browser(browser: Any, tmp_path: Path) -> None:
    station = Station(StationConfig(record_dir=tmp_path))
    server = GcsServer(station, port=0, token="correct-horse-battery")
    page = browser.new_page(viewport={"width": 1280, "height": 800})
    page.set_default_timeout(60_000)
    try:
        page.goto(server.url)
        page.get_by_text("qrbp ground station: access token").wait_for(timeout=90_000)
        assert page.get_by_role("button", name="EMERGENCY STOP").count() == 0
        dialog = page.get_by_role("dialog")
        box = dialog.get_by_role("textbox")
        enter = dialog.get_by_role("button", name="Enter")
        box.fill("wrong-token")
        box.press("Enter")
        # dispatched to the button itself: Playwright's hit test sees the modal body over it
        enter.dispatch_event("click")
        page.get_by_text("Wrong token").wait_for()
        assert station.session.state().clients == ()  # not admitted: cannot take control
        assert page.get_by_role("button", name="EMERGENCY STOP").count() == 0
        box.fill("correct-horse-battery")
        box.press("Enter")
        enter.dispatch_event("click")
        page.get_by_role("button", name="EMERGENCY STOP").wait_for()
        assert len(station.session.state().clients) == 1
    finally:
        page.close()
        server.close()
        station.close()


def test_stand_is_drawn_while_a_vehicle_is_on_one(page: Any, gcs: GcsServer) -> None:
    connection = gcs.station.connection
    (ui,) = wait_until(lambda: list(gcs.clients().values()), 30, "this browser's UI")
    nodes = ui.scene.ctx.client.scene._handle_from_node_name  # server-side scene of this browser
    connection.start_simulated(stand="pendulum-wood")
    try:
        # the parts are added one by one (rod, stud, label): wait for all of them
        parts = ("/stand/rod", "/vehicle/stand/stud", "/stand/foot_ns/label")
        wait_until(lambda: all(p in nodes for p in parts), 30, "the pendulum's parts in the scene")
        # the label reads "stand: pendulum-wood" (drawn in WebGL, not in the DOM)
    finally:
        connection.close()
    wait_until(lambda: not any(n.startswith("/stand") for n in nodes), 30, "the stand removed")
