"""The bench and flight-test tools: Parameters, Inspector and Actuator test tabs (thin views).

Each panel calls one service method per widget (``groundstation.services.parameters``,
``.inspector``, ``.actuator_test``); a refusal shows in the panel's status line and as a
notification. Reading (parameters, diffs, saving a file, the inspector) needs no control;
changing the vehicle (setting, restoring, starting the actuator test) does; stopping the
actuator test does not (any browser, like the emergency stop).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import viser

from flight.errors import QrbpError
from groundstation.panels.common import ClientContext, fmt
from groundstation.services.actuator_test import (
    N_MOTORS,
    ActuatorTestRequest,
    motors_from_choice,
)
from groundstation.services.parameters import DiffRow, ParamRow, format_value

MAX_ROWS = 40
INSPECTOR_PERIOD_S = 1.0
_MD_SPECIAL = str.maketrans({c: "\\" + c for c in "\\`*_{}[]<>|#"})


def md(text: str) -> str:
    """``text`` shown literally in markdown (parameter names are full of underscores)."""
    return text.translate(_MD_SPECIAL)


def _value(v: float | int | None, param_type: int = 9) -> str:
    if v is None:
        return "—"
    if isinstance(v, int):
        return str(v)
    return f"{float(format_value(v, param_type)):.7g}"


class _Status:
    """A status line under a panel; runs actions and shows their result or refusal."""

    def __init__(self, ctx: ClientContext, gui: Any) -> None:
        self.ctx = ctx
        self.text = gui.add_markdown("")

    def show(self, text: str) -> None:
        if self.text.content != text:
            self.text.content = text

    def run(self, action: str, fn: Callable[[], str | None], needs_control: bool) -> bool:
        try:
            if needs_control:
                self.ctx.station.session.require(self.ctx.client_id, action)
            done = fn()
        except QrbpError as err:
            self.show(f"**Refused:** {md(str(err))}")
            self.ctx.station.notices.error(f"{action}: refused", str(err), self.ctx.client_id)
            return False
        if done:
            self.show(done)
        return True

    def button(
        self, button: Any, action: str, fn: Callable[[], str | None], needs_control: bool
    ) -> None:
        button.on_click(lambda _e: self.run(action, fn, needs_control))


# ----------------------------------------------------------------------------- parameters


def param_table(rows: list[ParamRow]) -> str:
    if not rows:
        return "_No parameters (read them from the vehicle)._"
    shown = rows[:MAX_ROWS]
    lines = ["| Name | Value | Type | Range | Description |", "|---|---|---|---|---|"]
    for r in shown:
        mark = "" if r.is_default or r.default is None else " ✎"
        lines.append(
            f"| {md(r.name)}{mark} | {_value(r.value, r.param_type)} | {r.type_name} "
            f"| {md(r.range_text())} | {md(r.doc)} |"
        )
    if len(rows) > len(shown):
        lines.append(f"\n{len(rows) - len(shown)} more: narrow the search.")
    return "\n".join(lines)


def diff_table(rows: list[DiffRow], reference: str) -> str:
    if not rows:
        return f"No difference from {md(reference)}."
    lines = [f"| Name | Vehicle | {md(reference)} |", "|---|---|---|"]
    lines += [f"| {md(d.name)} | {_value(d.current)} | {_value(d.reference)} |" for d in rows]
    return "\n".join(lines)


class ParametersPanel:
    def __init__(self, ctx: ClientContext) -> None:
        self.ctx = ctx
        params = ctx.station.parameters
        gui = ctx.client.gui
        self.read = gui.add_button("Read parameters", icon=viser.Icon.REFRESH)
        self.search = gui.add_text("Search parameters", initial_value="")
        self.table = gui.add_markdown(param_table([]))
        self.name = gui.add_text("Parameter", initial_value="", hint="e.g. MPC_THR_HOVER")
        self.value = gui.add_text("New value", initial_value="")
        self.set = gui.add_button("Set parameter", icon=viser.Icon.PENCIL)
        default_file = ctx.station.config.record_dir / "params" / "vehicle.params"
        self.file = gui.add_text(
            "Parameter file",
            initial_value=str(default_file),
            hint="a QGroundControl .params file on the ground-station machine",
        )
        self.save = gui.add_button("Save to file", icon=viser.Icon.DEVICE_FLOPPY)
        self.restore = gui.add_button("Restore from file", icon=viser.Icon.UPLOAD)
        self.diff_file = gui.add_button("Diff against file", icon=viser.Icon.GIT_COMPARE)
        self.diff_defaults = gui.add_button("Diff against defaults", icon=viser.Icon.GIT_COMPARE)
        self.status = _Status(ctx, gui)
        self.diff = gui.add_markdown("")

        def read() -> str:
            n = params.refresh()
            self.render()
            return f"Read {n} parameters from the vehicle."

        def set_value() -> str:
            name = str(self.name.value).strip().upper()
            value = params.set(name, str(self.value.value), self.ctx.client_id)
            self.render()
            return f"Set {md(name)} = {_value(value)}."

        def save() -> str:
            n = params.save(self._path())
            return f"Saved {n} parameters to {md(str(self._path()))}."

        def restore() -> str:
            changed = params.restore(self._path(), self.ctx.client_id)
            self.render()
            names = ", ".join(changed) if changed else "nothing differed"
            return f"Restored from {md(str(self._path()))}: {md(names)}."

        def diff_file() -> None:
            self.diff.content = diff_table(params.diff_file(self._path()), self._path().name)

        def diff_defaults() -> None:
            self.diff.content = diff_table(params.diff_defaults(), "default")

        s = self.status
        s.button(self.read, "read parameters", read, needs_control=False)
        s.button(self.set, "set parameter", set_value, needs_control=True)
        s.button(self.save, "save parameters", save, needs_control=False)
        s.button(self.restore, "restore parameters", restore, needs_control=True)
        s.button(self.diff_file, "diff parameters", diff_file, needs_control=False)
        s.button(self.diff_defaults, "diff parameters", diff_defaults, needs_control=False)
        self.search.on_update(lambda _e: self.render())

    def _path(self) -> Path:
        return Path(str(self.file.value).strip()).expanduser()

    def render(self) -> None:
        text = param_table(self.ctx.station.parameters.rows(str(self.search.value)))
        if self.table.content != text:
            self.table.content = text


# ----------------------------------------------------------------------------- inspector


def inspector_table(rows: list[Any], source: str) -> str:
    head = f"Inspecting: {md(source)}"
    if not rows:
        return head + "\n\n_Nothing received yet._"
    lines = [head, "", "| Message | From | Hz | Count | Last value |", "|---|---|---|---|---|"]
    for r in rows:
        value = r.value if len(r.value) <= 90 else r.value[:89] + "…"
        lines.append(
            f"| {md(r.name)} | {r.source} | {fmt(r.rate_hz, '.1f')} | {r.count} | {md(value)} |"
        )
    return "\n".join(lines)


class InspectorPanel:
    def __init__(self, ctx: ClientContext) -> None:
        self.ctx = ctx
        gui = ctx.client.gui
        self.live = gui.add_checkbox("Live inspector", initial_value=True)
        self.filter = gui.add_text("Filter messages", initial_value="")
        self.table = gui.add_markdown("")
        self._next_s = 0.0
        self.filter.on_update(lambda _e: self.update(force=True))

    def update(self, force: bool = False) -> None:
        now = time.monotonic()
        if not force and (not self.live.value or now < self._next_s):
            return
        self._next_s = now + INSPECTOR_PERIOD_S
        inspector = self.ctx.station.inspector
        text = inspector_table(inspector.rows(str(self.filter.value)), inspector.source)
        if self.table.content != text:
            self.table.content = text


# ----------------------------------------------------------------------------- actuator test


class ActuatorTestPanel:
    def __init__(self, ctx: ClientContext) -> None:
        self.ctx = ctx
        service = ctx.station.actuator_test
        gui = ctx.client.gui
        self.info = gui.add_markdown("")
        choices = ["all", *(str(m) for m in range(1, N_MOTORS + 1))]
        self.motor = gui.add_dropdown("Motor", choices, initial_value="1")
        self.command = gui.add_slider(
            "Motor command", min=0.0, max=1.0, step=0.01, initial_value=0.1
        )
        self.duration = gui.add_number(
            "Duration (s)", initial_value=1.0, min=0.1, max=service.max_duration_s, step=0.1
        )
        self.props_off = gui.add_checkbox("Propellers are off", initial_value=False)
        self.start = gui.add_button(
            "Start actuator test", color="orange", icon=viser.Icon.PLAYER_PLAY
        )
        self.stop = gui.add_button(
            "Stop actuator test",
            color="red",
            icon=viser.Icon.PLAYER_STOP,
            hint="Any browser may stop it, with or without control",
        )
        self.state = gui.add_markdown("")
        self.status = _Status(ctx, gui)

        def start() -> str:
            request = ActuatorTestRequest(
                motors_from_choice(str(self.motor.value)),
                float(self.command.value),
                float(self.duration.value),
                bool(self.props_off.value),
            )
            service.start(self.ctx.client_id, request)
            self.update()
            return "Started."

        def stop() -> str:
            service.stop(self.ctx.client_id)
            self.update()
            return "Stop sent."

        self.status.button(self.start, "actuator test", start, needs_control=True)
        self.status.button(self.stop, "stop actuator test", stop, needs_control=False)
        self.update()

    def update(self) -> None:
        station = self.ctx.station
        stand = station.connection.stand if station.connection.connected else "no vehicle"
        where = "free flight: the test is refused" if stand == "free" else f"stand **{md(stand)}**"
        limit = station.actuator_test.max_duration_s
        text = f"On: {where}. At most {limit:g} s, disarmed only."
        if self.info.content != text:
            self.info.content = text
        status = station.actuator_test.status()
        line = status.describe() if status.running else md(status.describe())
        text = f"**Actuator test:** {line}"
        if self.state.content != text:
            self.state.content = text


class ToolTabs:
    """The three tabs of one browser; :meth:`update` runs on the page's text refresh."""

    def __init__(self, ctx: ClientContext, tabs: Any) -> None:
        with tabs.add_tab("Parameters", viser.Icon.ADJUSTMENTS):
            self.parameters = ParametersPanel(ctx)
        with tabs.add_tab("Inspector", viser.Icon.LIST_SEARCH):
            self.inspector = InspectorPanel(ctx)
        with tabs.add_tab("Actuators", viser.Icon.PROPELLER):
            self.actuators = ActuatorTestPanel(ctx)

    def update(self) -> None:
        self.inspector.update()
        self.actuators.update()
