"""The viser server of ``qrbp gcs``: access control, per-browser UI, the update loop.

- Binds 127.0.0.1 unless told otherwise; any other host needs an access token, which each browser
  must enter in a modal before it sees or can do anything (viser itself has no authentication).
- viser's public share link is disabled: the share button is hidden and share requests from a
  browser are refused (the handler viser registers is replaced).
- Every browser gets its own UI (``client.gui`` / ``client.scene``), built after it is admitted,
  and its own update cadence: pose 20 Hz, plots 10 Hz, text 4 Hz. UI callbacks are thin: each
  calls one service method through :meth:`ClientContext.act`, which checks control ownership.
"""

from __future__ import annotations

import contextlib
import hmac
import sys
import threading
import time
from typing import Any

import viser
from viser import _messages

from groundstation.panels.common import ClientContext
from groundstation.panels.control import ControlPanel, EmergencyStop, OwnershipPanel, StatusStrip
from groundstation.panels.health import HealthPanel
from groundstation.panels.plots import PlotsPanel
from groundstation.panels.scene import Airframe, ScenePanel, load_airframe
from groundstation.panels.tools import ToolTabs
from groundstation.panels.trajectories import TrajectoryPanel
from groundstation.services.access import check_bind
from groundstation.services.notifications import Notice
from groundstation.services.station import Station

POSE_HZ = 10.0
PLOT_HZ = 10.0
TEXT_HZ = 2.0


class ClientUi:
    """All panels of one admitted browser."""

    def __init__(self, ctx: ClientContext, airframe: Airframe) -> None:
        self.ctx = ctx
        gui = ctx.client.gui
        gui.configure_theme(show_share_button=False, control_width="large", show_logo=False)
        gui.set_panel_label("qrbp ground station")
        gui.main_panel.dock_left()
        gui.main_panel.set_width(400)
        ctx.client.camera.position = (-2.5, -2.5, -2.0)  # NED: south-west of the start, 2 m up
        ctx.client.camera.look_at = (0.0, 0.0, -0.5)
        self.estop = EmergencyStop(ctx)
        self.strip = StatusStrip(ctx)
        self.owner = OwnershipPanel(ctx)
        self.scene = ScenePanel(ctx, airframe)
        tabs = gui.add_tab_group()
        with tabs.add_tab("Vehicle", viser.Icon.PLUG):
            self.health = HealthPanel(ctx)
        with tabs.add_tab("Trajectory", viser.Icon.ROUTE):
            self.trajectories = TrajectoryPanel(ctx, self.scene)
        with tabs.add_tab("Control", viser.Icon.PLANE):
            self.control = ControlPanel(ctx)
        with tabs.add_tab("Logs", viser.Icon.FILE_ANALYTICS):
            self.logs = _build_logs_panel(ctx)
        self.tools = ToolTabs(ctx, tabs)  # Parameters, Inspector, Actuators
        self.plots = PlotsPanel(ctx)
        self._next = {"pose": 0.0, "plots": 0.0, "text": 0.0}

    def tick(self, now_s: float) -> None:
        """Called by the update loop; each part runs at its own rate."""
        if now_s >= self._next["pose"]:
            self._next["pose"] = now_s + 1.0 / POSE_HZ
            if self.health.live_3d.value:
                self.scene.update_pose()
        if now_s >= self._next["plots"]:
            self._next["plots"] = now_s + 1.0 / PLOT_HZ
            self.plots.update()
        if now_s >= self._next["text"]:
            self._next["text"] = now_s + 1.0 / TEXT_HZ
            self.health.update()
            self.strip.update()
            self.owner.update()
            self.control.update()
            self.trajectories.refresh()
            self.scene.update_slow()
            self.logs.refresh_recorded()
            self.tools.update()


def _build_logs_panel(ctx: ClientContext) -> Any:
    from groundstation.panels.logs import LogsPanel

    return LogsPanel(ctx)


class GcsServer:
    """The running ground-station server (one per process)."""

    def __init__(
        self, station: Station, host: str = "127.0.0.1", port: int = 8080, token: str | None = None
    ) -> None:
        check_bind(host, token)
        self.station = station
        self.token = token
        # viser prints a banner on stdout; stdout belongs to the CLI (``--json``), so send it to stderr
        with contextlib.redirect_stdout(sys.stderr):
            self.server = viser.ViserServer(host=host, port=port, label="qrbp gcs", verbose=False)
        self._disable_share()
        self.airframe = load_airframe()
        self._lock = threading.Lock()
        self._uis: dict[int, ClientUi] = {}
        self._stop = threading.Event()
        self.server.on_client_connect(self._on_connect)
        self.server.on_client_disconnect(self._on_disconnect)
        station.notices.subscribe(self._on_notice)
        # control changes hands: every browser's ownership line follows within one loop period
        self._owner_changed = threading.Event()
        station.session.on_change(lambda _state: self._owner_changed.set())
        self._thread = threading.Thread(target=self._loop, name="gcs-update", daemon=True)
        self._thread.start()

    @property
    def port(self) -> int:
        """The port actually bound (viser silently takes the next free one when busy)."""
        return int(self.server.get_port())

    @property
    def url(self) -> str:
        host = self.server._websock_server._host  # the bound host as given
        shown = "127.0.0.1" if host in ("127.0.0.1", "localhost") else host
        return f"http://{shown}:{self.port}"

    # ---------------------------------------------------------------- share link
    def _disable_share(self) -> None:
        ws = self.server._websock_server
        ws.unregister_handler(_messages.ShareUrlRequest)
        ws.register_handler(_messages.ShareUrlRequest, self._refuse_share)
        self.server.request_share_url = self._refuse_share_call  # type: ignore[method-assign]

    def _refuse_share(self, client_id: int, message: object) -> None:
        client = self.server.get_clients().get(client_id)
        if client is not None:
            client.add_notification(
                "Share link disabled", "qrbp gcs never opens a public link.", color="red"
            )

    @staticmethod
    def _refuse_share_call(verbose: bool = True) -> None:
        return None

    # ---------------------------------------------------------------- clients
    def _on_connect(self, client: viser.ClientHandle) -> None:
        if self.token is None:
            self._admit(client)
        else:
            self._ask_token(client)

    def _ask_token(self, client: viser.ClientHandle) -> None:
        gui = client.gui
        gui.configure_theme(show_share_button=False, show_logo=False)
        with gui.add_modal("qrbp ground station: access token") as modal:
            text = gui.add_text("Token", initial_value="")
            enter = gui.add_button("Enter")
            status = gui.add_markdown("")
        failures = [0]

        def check(_: object) -> None:
            assert self.token is not None
            if hmac.compare_digest(str(text.value).encode(), self.token.encode()):
                modal.close()
                self._admit(client)
            else:
                failures[0] += 1
                status.content = f"**Wrong token** ({failures[0]} failed attempt(s))."
                text.value = ""  # type: ignore[misc]  # viser: settable

        enter.on_click(check)

    def _admit(self, client: viser.ClientHandle) -> None:
        self.station.session.join(client.client_id)
        ctx = ClientContext(client, self.station)
        ui = ClientUi(ctx, self.airframe)
        with self._lock:
            self._uis[client.client_id] = ui

    def _on_disconnect(self, client: viser.ClientHandle) -> None:
        with self._lock:
            self._uis.pop(client.client_id, None)
        self.station.session.leave(client.client_id)

    def _on_notice(self, notice: Notice) -> None:
        with self._lock:
            uis = list(self._uis.items())
        for cid, ui in uis:
            if notice.client_id is None or notice.client_id == cid:
                ui.ctx.notify(notice)

    # ---------------------------------------------------------------- update loop
    def _loop(self) -> None:
        period = 1.0 / (2 * max(POSE_HZ, PLOT_HZ))
        while not self._stop.wait(period):
            now = time.monotonic()
            with self._lock:
                uis = list(self._uis.values())
            owner_changed = self._owner_changed.is_set()
            self._owner_changed.clear()
            for ui in uis:
                try:
                    if owner_changed:
                        ui.owner.update()
                    ui.tick(now)
                except (RuntimeError, KeyError, AttributeError) as err:
                    # a browser closing mid-update; the disconnect handler removes it
                    if not self._stop.is_set():
                        print(f"gcs: update of browser #{ui.ctx.client_id} failed: {err}")

    def clients(self) -> dict[int, ClientUi]:
        with self._lock:
            return dict(self._uis)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        with contextlib.redirect_stdout(sys.stderr):
            self.server.stop()
