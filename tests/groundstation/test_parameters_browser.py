"""The Parameters tab in real headless Chromium against the embedded simulated vehicle: a
parameter edited, saved to a .params file, changed, restored; an out-of-range value refused."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from gcs_helpers import page_in_control, serving, wait_until

from groundstation.panels.app import GcsServer
from groundstation.services.parameters import read_params_file
from groundstation.services.station import Station, StationConfig

pytestmark = [pytest.mark.browser, pytest.mark.slow]


@pytest.fixture(scope="module")
def gcs(tmp_path_factory: pytest.TempPathFactory) -> Iterator[GcsServer]:
    config = StationConfig(record_dir=tmp_path_factory.mktemp("flights"), stand="thrust")
    with serving(Station(config)) as server:
        yield server


@pytest.fixture(scope="module")
def page(browser: Any, gcs: GcsServer) -> Iterator[Any]:
    with page_in_control(browser, gcs.url, height=900) as p:
        p.get_by_role("tab", name="Parameters").click()
        yield p


def panel(gcs: GcsServer) -> Any:
    (ui,) = wait_until(lambda: list(gcs.clients().values()), 30, "the browser's UI")
    return ui.tools.parameters


def text_field(page: Any, label: str) -> Any:
    """viser 1.1's text input: its label's ``for`` names no element (the input gets Mantine's own
    id), so the input is found beside the label in the same row."""
    return page.locator(
        f"xpath=//label[normalize-space(.)='{label}']/../../following-sibling::div[1]//input"
    )


def type_into(page: Any, gcs: GcsServer, label: str, text: str, attr: str) -> None:
    """Fill a text field and wait until the server has the value (viser sends it on change)."""
    box = text_field(page, label)
    box.fill(text)
    box.press("Enter")
    wait_until(lambda: str(getattr(panel(gcs), attr).value) == text, 10, f"{label} = {text}")


def set_in_page(page: Any, gcs: GcsServer, name: str, value: str) -> None:
    type_into(page, gcs, "Parameter", name, "name")
    type_into(page, gcs, "New value", value, "value")
    page.get_by_role("button", name="Set parameter").click()


def test_edit_save_change_restore(page: Any, gcs: GcsServer, tmp_path: Path) -> None:
    vehicle_params = gcs.station.connection.server.params
    page.get_by_role("button", name="Read parameters").click()
    page.get_by_text("Read 22 parameters from the vehicle.").wait_for()
    page.get_by_text("U1 that hovers").wait_for()  # the table shows the metadata

    set_in_page(page, gcs, "MPC_THR_HOVER", "0.55")
    page.get_by_text("Set MPC_THR_HOVER = 0.55.").wait_for()
    assert vehicle_params.get("MPC_THR_HOVER") == pytest.approx(0.55)

    path = tmp_path / "stand.params"
    type_into(page, gcs, "Parameter file", str(path), "file")
    page.get_by_role("button", name="Save to file").click()
    page.get_by_text("Saved 22 parameters to").wait_for()
    saved = {e.name: e for e in read_params_file(path)}
    assert (
        saved["MPC_THR_HOVER"].value == pytest.approx(0.55)
        and saved["MPC_THR_HOVER"].param_type == 9
    )
    assert "1\t1\tMPC_THR_HOVER\t0.550000011920928955\t9\n" in path.read_text()

    set_in_page(page, gcs, "MPC_THR_HOVER", "0.62")
    page.get_by_text("Set MPC_THR_HOVER = 0.62.").wait_for()
    assert vehicle_params.get("MPC_THR_HOVER") == pytest.approx(0.62)

    page.get_by_role("button", name="Diff against file").click()
    page.get_by_role("columnheader", name="stand.params").wait_for()
    assert "| MPC\\_THR\\_HOVER | 0.62 | 0.55 |" in panel(gcs).diff.content

    page.get_by_role("button", name="Restore from file").click()
    wait_until(
        lambda: abs(vehicle_params.get("MPC_THR_HOVER") - 0.55) < 1e-6, 10, "the restored value"
    )
    page.get_by_text(f"Restored from {path}: MPC_THR_HOVER.").wait_for()
    changes = [
        (c["name"], c["new"], c["source"].split()[0]) for c in gcs.station.parameters.changes()
    ]
    assert changes[-3:] == [
        ("MPC_THR_HOVER", 0.55, "edit"),
        ("MPC_THR_HOVER", 0.62, "edit"),
        ("MPC_THR_HOVER", pytest.approx(0.55), "restore"),
    ]


def test_out_of_range_value_is_refused_in_the_page(page: Any, gcs: GcsServer) -> None:
    vehicle_params = gcs.station.connection.server.params
    before = vehicle_params.get("MPC_THR_HOVER")
    n_changes = len(gcs.station.parameters.changes())
    set_in_page(page, gcs, "MPC_THR_HOVER", "0.95")
    page.get_by_text(
        "Refused: parameter MPC_THR_HOVER = 0.95: out of range; expected 0.1..0.8 norm"
    ).wait_for()
    assert vehicle_params.get("MPC_THR_HOVER") == before
    set_in_page(page, gcs, "BAT_N_CELLS", "6.5")
    page.get_by_text(
        "Refused: parameter BAT_N_CELLS = 6.5: expected a whole number (INT32)"
    ).wait_for()
    assert vehicle_params.get("BAT_N_CELLS") == 6
    assert len(gcs.station.parameters.changes()) == n_changes  # nothing was sent, nothing logged


def test_inspector_tab_lists_messages_with_rates(page: Any, gcs: GcsServer) -> None:
    page.get_by_role("tab", name="Inspector").click()
    page.get_by_text("Inspecting: MAVLink messages").wait_for()
    row = page.get_by_role("row").filter(has=page.get_by_role("cell", name="ODOMETRY", exact=True))
    row.first.wait_for()
    cells = row.first.get_by_role("cell").all_inner_texts()
    assert cells[1] == "1/1"
    assert 50.0 <= float(cells[2]) <= 150.0, cells  # asked for 100 Hz
    assert cells[4].startswith("time_usec=")
    page.get_by_role("tab", name="Parameters").click()
