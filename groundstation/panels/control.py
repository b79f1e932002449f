"""Control: emergency stop (always visible), control ownership, controller and calibration choice,
arm/start/hold/land/stop."""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from pathlib import Path

import viser

from groundstation.panels.common import ClientContext, fmt
from groundstation.services.calibrations import entry_label
from groundstation.services.controller_host import ControllerChoice


class EmergencyStop:
    """The red button at the top of the main panel, outside every tab, for every browser.

    Decision: any connected (authenticated) browser may press it, with or without control; an
    observer who sees something wrong must not first negotiate ownership.
    """

    def __init__(self, ctx: ClientContext) -> None:
        self.ctx = ctx
        self.button = ctx.client.gui.add_button(
            "EMERGENCY STOP",
            color="red",
            icon=viser.Icon.HAND_STOP,
            hint="Zero the outputs and force-disarm now (any browser may press it)",
            order=-100,
        )
        self.button.on_click(
            ctx.on_click("emergency stop", ctx.station.host.emergency_stop, needs_control=False)
        )


def status_strip_text(view: object, run_state: str, estop_at_s: float | None) -> str:
    """One line: link, armed, mode, run state, battery, E-STOP (a pure function, for tests too)."""
    from groundstation.services.connection import HealthView

    assert isinstance(view, HealthView)
    if not view.connected:
        parts = ["**Link:** not connected", "**Armed:** --", "**Mode:** --"]
        battery = "--"
    else:
        age = view.heartbeat_age_s
        link = (
            f"STALE {age:.0f} s"
            if age > 2.0
            else f"ok {fmt(round(view.link_quality * 20) * 5, '.0f', ' %')}"
        )
        parts = [
            f"**Link:** {link}",
            f"**Armed:** {'**ARMED**' if view.armed else 'no'}",
            f"**Mode:** {view.mode}",
        ]
        battery = (
            f"{fmt(view.battery_v, '.1f', ' V')} {fmt(view.battery_remaining * 100, '.0f', ' %')}"
        )
    estop = (
        "ready"
        if estop_at_s is None
        else "**pressed** at " + time.strftime("%H:%M:%S", time.localtime(estop_at_s))
    )
    parts += [f"**Run state:** {run_state}", f"**Battery:** {battery}", f"**E-STOP:** {estop}"]
    return " · ".join(parts)


class StatusStrip:
    """Link, armed, mode, run state, battery and E-STOP above the tabs: the same on every tab."""

    def __init__(self, ctx: ClientContext) -> None:
        self.ctx = ctx
        self.text = ctx.client.gui.add_markdown(self._text(), order=-95)

    def _text(self) -> str:
        station = self.ctx.station
        return status_strip_text(
            station.connection.health_view(), station.host.status().state, station.host.estop_at_s
        )

    def update(self) -> None:
        text = self._text()
        if self.text.content != text:
            self.text.content = text


class OwnershipPanel:
    """Who holds control, and the take/release buttons (per browser)."""

    def __init__(self, ctx: ClientContext) -> None:
        self.ctx = ctx
        gui = ctx.client.gui
        self.text = gui.add_markdown("", order=-90)
        self.take = gui.add_button("Take control", icon=viser.Icon.LOCK, order=-89)
        self.release = gui.add_button(
            "Release control", icon=viser.Icon.LOCK_OPEN, order=-88, visible=False
        )
        session = ctx.station.session
        self.take.on_click(lambda _: self._act("take control", session.take))
        self.release.on_click(lambda _: self._act("release control", session.release))
        self.update()

    def _act(self, action: str, fn: Callable[[int], None]) -> None:
        self.ctx.act(action, lambda: fn(self.ctx.client_id), needs_control=False)
        self.update()  # this browser sees the result now, not at the next text refresh

    def update(self) -> None:
        state = self.ctx.station.session.state()
        mine = state.holder == self.ctx.client_id
        text = f"**Control:** {state.describe_for(self.ctx.client_id)} ({len(state.clients)} browser(s) connected)"
        if self.text.content != text:
            self.text.content = text
        if self.take.visible == mine:
            self.take.visible = not mine
            self.release.visible = mine


class ControlPanel:
    """Controller and gain set, arm (with a confirmation modal), start, hold, land, stop, recording."""

    def __init__(self, ctx: ClientContext) -> None:
        self.ctx = ctx
        host = ctx.station.host
        gui = ctx.client.gui
        self.options = host.options()
        names = list(self.options)
        choice = (
            host.choice
            if host.choice.name in self.options
            else ControllerChoice(names[0], self.options[names[0]][0])
        )
        self.controller = gui.add_dropdown("Controller", names, initial_value=choice.name)
        sets = list(self.options[choice.name])
        self.gain_set = gui.add_dropdown(
            "Gain set", sets, initial_value=choice.gain_set if choice.gain_set in sets else sets[0]
        )
        self.adaptation = gui.add_checkbox("Adaptation", initial_value=choice.adaptation)
        self.apply = gui.add_button("Use this controller", icon=viser.Icon.CHECK)
        self.calibration = CalibrationPicker(ctx)
        self.recording = gui.add_checkbox(
            "Record flight (MCAP)", initial_value=ctx.station.recording.enabled
        )
        self.arm = gui.add_button("Arm…", color="orange", icon=viser.Icon.ALERT_TRIANGLE)
        self.buttons = gui.add_button_group("Flight", ("Start", "Hold", "Land", "Stop"))
        self.status = gui.add_markdown("")

        self.controller.on_update(self._on_controller)
        self.apply.on_click(ctx.on_click("choose controller", self._choose))
        self.recording.on_update(self._on_recording)
        self.arm.on_click(ctx.on_click("arm", self._open_arm_modal))
        actions = {"Start": host.start, "Hold": host.hold, "Land": host.land, "Stop": host.stop}
        self.buttons.on_click(lambda event: self._flight_action(actions, event.target.value))

    def _flight_action(self, actions: Mapping[str, Callable[[], object]], name: str) -> None:
        self.ctx.act(name.lower(), actions[name])
        self.update()  # the new run state shows now, not at the next text refresh

    def _on_controller(self, _: object) -> None:
        sets = list(self.options.get(self.controller.value, ()))
        if sets:
            keep = self.gain_set.value in sets  # the same gain set under the other controller
            current = self.gain_set.value
            self.gain_set.options = sets
            self.gain_set.value = current if keep else sets[0]  # type: ignore[misc]  # viser: settable

    def _choose(self) -> None:
        choice = ControllerChoice(
            self.controller.value, self.gain_set.value, bool(self.adaptation.value)
        )
        self.ctx.station.host.choose(choice)
        self.ctx.station.notices.info(
            "Controller", f"{choice.name}/{choice.gain_set} for the next flight"
        )

    def _on_recording(self, _: object) -> None:
        wanted = bool(self.recording.value)

        def apply() -> None:
            self.ctx.station.recording.set_enabled(wanted)

        if not self.ctx.act("recording", apply):
            self.recording.value = self.ctx.station.recording.enabled  # type: ignore[misc]  # viser: settable

    def _open_arm_modal(self) -> None:
        """The explicit confirmation: shows what will be armed and with what; Confirm arms."""
        self._choose()
        check = self.ctx.station.host.arm_check()
        gui = self.ctx.client.gui
        with gui.add_modal("Arm the vehicle?") as modal:
            gui.add_markdown(check.summary)
            if not check.ok:
                gui.add_markdown("**Cannot arm:** " + "; ".join(check.problems))
            confirm = gui.add_button("Confirm: ARM", color="red", disabled=not check.ok)
            cancel = gui.add_button("Cancel")

            def do_arm(_: object) -> None:
                modal.close()
                self.ctx.act("arm", lambda: self.ctx.station.host.arm(confirmed=True))

            confirm.on_click(do_arm)
            cancel.on_click(lambda _: modal.close())

    def update(self) -> None:
        s = self.ctx.station.host.status()
        lines = [
            f"**Run:** {s.state}"
            + (f" at t = {fmt(s.t_s, '.1f', ' s')}" if s.state != "NO RUN" else ""),
            f"**Next flight:** {self._next_trajectory()}  ",
            f"**Trajectory:** {s.trajectory or '(none flown yet)'}  ",
            f"**Controller:** {s.controller}  ",
            f"**Calibration:** {self.ctx.station.calibrations.selected_path.name}  ",
            f"**Recording:** {s.recording}",
        ]
        if s.reason:
            lines.insert(1, f"_{s.reason}_  ")
        text = "  \n".join(lines)
        if self.status.content != text:
            self.status.content = text

    def _next_trajectory(self) -> str:
        sel = self.ctx.station.store.selected
        return f"{sel.name} ({sel.summary})" if sel else "none (Trajectory tab)"


class CalibrationPicker:
    """The calibration of the next flight: ``calib_data/`` newest first (rig, date, fit quality)."""

    def __init__(self, ctx: ClientContext) -> None:
        self.ctx = ctx
        gui = ctx.client.gui
        self._paths: dict[str, Path] = {}
        labels = self._list()
        self.dropdown = gui.add_dropdown(
            "Calibration", labels, initial_value=self._selected_label(labels)
        )
        self.refresh = gui.add_button("Rescan calibrations", icon=viser.Icon.REFRESH)
        self.dropdown.on_update(lambda _: self._on_pick())
        self.refresh.on_click(lambda _: self._rescan())

    def _list(self) -> list[str]:
        entries = [e for e in self.ctx.station.calibrations.entries() if not e.error]
        self._paths = {entry_label(e): e.path for e in entries}
        return list(self._paths)

    def _selected_label(self, labels: list[str]) -> str:
        chosen = self.ctx.station.calibrations.selected_path.resolve()
        for label in labels:
            if self._paths[label].resolve() == chosen:
                return label
        return labels[0]

    def _on_pick(self) -> None:
        path = self._paths.get(self.dropdown.value)
        catalog = self.ctx.station.calibrations
        if path is None or path.resolve() == catalog.selected_path.resolve():
            return

        def pick() -> None:
            catalog.select(path)
            self.ctx.station.notices.info("Calibration", f"{path} for the next flight")

        if not self.ctx.act("choose calibration", pick):
            self.dropdown.value = self._selected_label(list(self._paths))  # type: ignore[misc]  # viser: settable

    def _rescan(self) -> None:
        labels = self._list()
        self.dropdown.options = labels
        self.dropdown.value = self._selected_label(labels)  # type: ignore[misc]  # viser: settable
