"""The status strip's line and the profile parameters' labels (pure functions of the panels)."""

from __future__ import annotations

from groundstation.panels.control import status_strip_text
from groundstation.panels.trajectories import parameter_label, profile_parameters
from groundstation.services.connection import HealthView


def view(**changes: object) -> HealthView:
    values: dict[str, object] = dict(
        connected=True,
        label="sim",
        heartbeat_age_s=0.2,
        mode="HOLD",
        armed=False,
        battery_v=24.3,
        battery_remaining=0.87,
        link_quality=1.0,
        prearm_ok=True,
        sensors_ok=True,
    )
    values.update(changes)
    return HealthView(**values)  # type: ignore[arg-type]


def test_strip_names_link_armed_mode_run_battery_and_estop() -> None:
    text = status_strip_text(view(), "NO RUN", None)
    assert text == (
        "**Link:** ok 100 % · **Armed:** no · **Mode:** HOLD · **Run state:** NO RUN · "
        "**Battery:** 24.3 V 87 % · **E-STOP:** ready"
    )
    armed = status_strip_text(view(armed=True, mode="OFFBOARD"), "RUNNING", 0.0)
    assert "**Armed:** **ARMED**" in armed and "**Mode:** OFFBOARD" in armed
    assert "**Run state:** RUNNING" in armed and "**E-STOP:** **pressed** at " in armed


def test_strip_shows_a_stale_or_missing_link() -> None:
    assert "**Link:** STALE 4 s" in status_strip_text(view(heartbeat_age_s=4.2), "ARMED", None)
    gone = status_strip_text(HealthView.disconnected(), "NO RUN", None)
    assert gone.startswith("**Link:** not connected · **Armed:** -- · **Mode:** --")


def test_profile_parameters_are_labelled_with_units() -> None:
    assert parameter_label("altitude_m") == "Altitude (m)"
    assert parameter_label("climb_rate_m_s") == "Climb rate (m/s)"
    assert parameter_label("hold_s") == "Hold (s)"
    assert parameter_label("x_ramp_s") == "X ramp (s)"
    labels = [parameter_label(k) for k in profile_parameters("forward")]
    assert all("_" not in label and label.endswith(")") for label in labels), labels
