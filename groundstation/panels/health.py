"""Connection and health: heartbeat age, mode, armed, battery, link quality, pre-arm."""

from __future__ import annotations

import viser

from groundstation.panels.common import ClientContext, fmt


def health_markdown(h: object) -> str:
    """The health table (a pure function of a HealthView, for tests too)."""
    from groundstation.services.connection import HealthView

    assert isinstance(h, HealthView)
    if not h.connected:
        return f"**Vehicle:** {h.label} — not connected"
    stale = h.heartbeat_age_s > 2.0
    rows = [
        ("Vehicle", h.label),
        # shown to 0.5 s: finer changes would re-render the panel on every refresh
        (
            "Heartbeat age",
            fmt(round(h.heartbeat_age_s * 2) / 2, ".1f", " s") + (" ⚠ stale" if stale else ""),
        ),
        ("Mode", h.mode),
        ("Armed", "**ARMED**" if h.armed else "disarmed"),
        (
            "Battery",
            f"{fmt(h.battery_v, '.2f', ' V')} ({fmt(h.battery_remaining * 100, '.0f', ' %')})",
        ),
        ("Link quality", fmt(round(h.link_quality * 20) * 5, ".0f", " %")),
        ("Pre-arm", "ok" if h.prearm_ok else "**failing**"),
        ("Sensors", "ok" if h.sensors_ok else "**unhealthy**"),
    ]
    return "| | |\n|---|---|\n" + "\n".join(f"| {k} | {v} |" for k, v in rows)


DEFAULT_VEHICLE_URL = "udpin:0.0.0.0:14540"  # where PX4 (and PX4 SITL) sends to a companion


class HealthPanel:
    """Health table, and connecting: a URL for a real vehicle, or the embedded simulated one."""

    def __init__(self, ctx: ClientContext) -> None:
        self.ctx = ctx
        gui = ctx.client.gui
        self.text = gui.add_markdown(health_markdown(ctx.station.connection.health_view()))
        self.live_3d = gui.add_checkbox(
            "Live 3D view",
            initial_value=True,
            hint="Off: the 3D vehicle stops following telemetry (each redraw is costly on "
            "software-rendered browsers; plots and controls stay live)",
        )
        with gui.add_folder("Connection", expand_by_default=False):
            self.url = gui.add_text(
                "Vehicle URL", initial_value=ctx.station.config.connect_url or DEFAULT_VEHICLE_URL
            )
            self.connect = gui.add_button("Connect to URL", icon=viser.Icon.PLUG)
            self.simulate = gui.add_button("Start simulated vehicle", icon=viser.Icon.CPU)
            self.disconnect = gui.add_button("Disconnect", icon=viser.Icon.PLUG_X)
        station = ctx.station
        self.connect.on_click(ctx.on_click("connect", lambda: station.connect(str(self.url.value))))
        self.simulate.on_click(ctx.on_click("start simulated vehicle", station.start_simulated))
        self.disconnect.on_click(ctx.on_click("disconnect", station.disconnect))

    def update(self) -> None:
        text = health_markdown(self.ctx.station.connection.health_view())
        if self.text.content != text:
            self.text.content = text
