"""Ground station speed: responsiveness under a 2,000 msg/s telemetry flood, bytes/s to one
browser during a live flight, and click-to-command-on-the-link time.

Everything is real: the viser server of ``qrbp gcs``, Debian's headless Chromium driven by
Playwright, MAVLink over loopback UDP.

Phase 1, flood: a minimal MAVLink autopilot written here (HEARTBEAT 1 Hz, SYS_STATUS 1 Hz,
ODOMETRY at ``--flood-hz``, COMMAND_ACK for every command) is the vehicle; the ground station
connects to it with ``--connect``-style URL, exactly as to a real one. Measured while it streams:
the browser's frame rate, the round trip click -> server -> page ("Take control" until the page
says "You hold control."), and click -> the force-disarm COMMAND_LONG arriving at the vehicle's
socket (EMERGENCY STOP clicks).

Phase 2, live flight: the embedded simulated vehicle (``sim:``) flies the short hover
profile armed from the page; the websocket frames the browser receives are counted (all of them:
plots, 3D pose, text) and divided by the flight's wall time. While it flies, presses of a
harmless button ("Preview in 3D") are timed to their server callback; after landing, EMERGENCY
STOP presses are timed to the moment the COMMAND_LONG leaves through the ground station's link
(with the live 3D view on, then off).

Phase 3, consecutive flights (``--hover-flights N``): N short hover flights armed and started
from the page (Control tab, "Arm…", "Confirm: ARM", "Start") with a second browser open and
watching; counts the watchdog's aborts (each with its reason) and the runner's tick lateness over
every tick of every flight.

Phase 4, charts (``--page-loads N``): N page loads while the (disarmed) simulated vehicle streams;
each chart is read from the page (uPlot's x scale against its data, and the dark pixels of its
canvas, as in tests/groundstation/test_browser_charts.py); a chart blank in three reads 0.3 s
apart counts as blank.

Clicks are mouse presses at the button's centre (see :func:`press`); the figure Playwright's
``locator.click()`` gives is printed next to it, labelled, because it adds the harness's own
waits for two stable animation frames.

Run: ``python benchmarks/bench_gcs.py [--flood-hz 2000] [--clicks 10] [--hover-flights 20]
[--page-loads 100] [--json]``.
Targets: <= 0.5 MiB/s to one browser; click -> link < 100 ms; over 20 flights no watchdog abort
and tick lateness p99 <= 5 ms; no chart blank over 100 page loads.
"""

from __future__ import annotations

import argparse
import json
import socket
import sys
import threading
import time
from pathlib import Path
from tempfile import mkdtemp
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2

from groundstation.panels.app import GcsServer
from groundstation.panels.trajectories import TrajectoryPanel
from groundstation.services.controller_host import ControllerChoice
from groundstation.services.station import Station, StationConfig

CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
ARM_DISARM = mavlink2.MAV_CMD_COMPONENT_ARM_DISARM


class FloodVehicle:
    """A tiny PX4-like MAVLink endpoint that streams ODOMETRY as fast as asked."""

    def __init__(self, rate_hz: float) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.001)
        self.port = int(self.sock.getsockname()[1])
        self.mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
        self.rate_hz = rate_hz
        self.peer: tuple[str, int] | None = None
        self.sent = 0
        self.disarm_rx_s: list[float] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _send(self, msg: Any) -> None:
        if self.peer is not None:
            self.sock.sendto(msg.pack(self.mav), self.peer)
            self.sent += 1

    def _receive(self) -> None:
        while True:
            try:
                data, addr = self.sock.recvfrom(65536)
            except (TimeoutError, BlockingIOError):
                return
            now = time.monotonic()
            self.peer = addr
            for byte_msg in self._parse(data):
                if byte_msg.get_type() == "COMMAND_LONG":
                    if byte_msg.command == ARM_DISARM and byte_msg.param1 == 0:
                        self.disarm_rx_s.append(now)
                    self._send(
                        mavlink2.MAVLink_command_ack_message(
                            byte_msg.command, mavlink2.MAV_RESULT_ACCEPTED
                        )
                    )

    def _parse(self, data: bytes) -> list[Any]:
        try:
            return self.mav.parse_buffer(data) or []
        except mavlink2.MAVError:
            return []

    def _run(self) -> None:
        period = 1.0 / self.rate_hz
        next_odo = time.monotonic()
        next_slow = next_odo
        t0 = next_odo
        while not self._stop.is_set():
            self._receive()
            now = time.monotonic()
            if now >= next_slow:
                next_slow += 1.0
                custom = (4 << 16) | (3 << 24)  # PX4 AUTO.LOITER
                self._send(mavlink2.MAVLink_heartbeat_message(2, 12, 1, custom, 3, 3))
                present = 0x3FFFFFFF | 0x10000000  # incl. pre-arm check bit
                self._send(
                    mavlink2.MAVLink_sys_status_message(
                        present, present, present, 500, 24000, -1, 90, 0, 0, 0, 0, 0, 0
                    )
                )
            n = 0
            while now >= next_odo and n < 200:
                t = next_odo - t0
                self._send(
                    mavlink2.MAVLink_odometry_message(
                        int(t * 1e6),
                        1,
                        8,
                        0.0,
                        0.0,
                        -0.01 * np.sin(t),
                        [1.0, 0.0, 0.0, 0.0],
                        0.0,
                        0.0,
                        0.0,
                        0.0,
                        0.0,
                        0.0,
                        [float("nan")] * 21,
                        [float("nan")] * 21,
                        0,
                        0,
                        0,
                    )
                )
                next_odo += period
                n += 1
            time.sleep(0.0005)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        self.sock.close()


SENT = {"bytes": 0, "frames": 0}
"""Bytes and websocket messages the server sent (all browsers; the benchmark opens one)."""


def count_server_sends() -> None:
    """Count what viser's websocket server sends (its browser client reads the socket in a
    worker, out of Playwright's sight, so the count is taken at the sending end)."""
    from websockets.asyncio.server import ServerConnection

    original = ServerConnection.send

    async def send(self: Any, message: Any, *args: Any, **kwargs: Any) -> None:
        SENT["bytes"] += len(message)
        SENT["frames"] += 1
        await original(self, message, *args, **kwargs)

    ServerConnection.send = send  # type: ignore[method-assign]


def open_page(browser: Any, url: str) -> tuple[Any, dict[str, int]]:
    page = browser.new_page(viewport={"width": 1280, "height": 800})
    page.set_default_timeout(90_000)
    received = SENT
    page.goto(url)
    page.get_by_role("button", name="EMERGENCY STOP").wait_for()
    return page, received


def frame_rate(page: Any, seconds: float = 3.0) -> float:
    return float(
        page.evaluate(
            """(ms) => new Promise(r => { let n = 0; const t0 = performance.now();
            const f = () => { n++; if (performance.now() - t0 < ms) requestAnimationFrame(f);
            else r(n * 1000 / (performance.now() - t0)); }; requestAnimationFrame(f); })""",
            seconds * 1000,
        )
    )


def press(page: Any, name: str, how: str = "press") -> float:
    """Click the button called ``name``; returns the monotonic time of the click.

    ``press``: a mouse press and release at the button's centre, dispatched at once, as a person's
    click arrives (the button's box is read before the clock starts). ``locator``: Playwright's
    ``locator.click()``, which first waits until the button is visible, enabled and stable over
    two animation frames -- on a software-rendered page that wait is most of the figure, and it
    is the test harness's, not the user's.
    """
    button = page.get_by_role("button", name=name)
    if how == "locator":
        t0 = time.monotonic()
        button.click()
        return t0
    box = button.bounding_box()
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(x, y)
    t0 = time.monotonic()
    page.mouse.click(x, y)
    return t0


def ownership_round_trips(page: Any, n: int, how: str = "press") -> list[float]:
    """Take control until the page says so (the server's reply drawn in the page)."""
    out = []
    for _ in range(n):
        page.get_by_role("button", name="Take control").wait_for()
        t0 = press(page, "Take control", how)
        page.get_by_text("You hold control.").wait_for()
        out.append(time.monotonic() - t0)
        page.get_by_role("button", name="Release control").click()
        page.get_by_role("button", name="Take control").wait_for()
    return out


def press_latencies(
    page: Any, name: str, events: list[float], n: int, how: str = "press", pause_s: float = 0.3
) -> list[float]:
    """Press button ``name`` n times; ``events`` gets the monotonic time of what each press
    causes (a disarm reaching the link, a server callback); returns press -> event, seconds."""
    out = []
    for _ in range(n):
        before = len(events)
        t0 = press(page, name, how)
        deadline = t0 + 10
        while len(events) == before and time.monotonic() < deadline:
            time.sleep(0.001)
        if len(events) > before:
            out.append(events[before] - t0)
        time.sleep(pause_s)
    return out


def estop_to_link(page: Any, arrivals: list[float], n: int, how: str = "press") -> list[float]:
    """EMERGENCY STOP presses; ``arrivals`` gets the time each disarm reaches the link."""
    return press_latencies(page, "EMERGENCY STOP", arrivals, n, how)


def stats_ms(values: list[float]) -> dict[str, float]:
    if not values:
        return {"n": 0}
    v = np.asarray(values) * 1e3
    return {
        "n": len(v),
        "p50": round(float(np.percentile(v, 50)), 1),
        "p95": round(float(np.percentile(v, 95)), 1),
        "max": round(float(v.max()), 1),
    }


def _serve_flood(rate_hz: float, out: Any, stop: Any) -> None:
    """Child process: the flood vehicle (its own interpreter, so its sending does not compete
    with the ground station for the GIL, as a real vehicle would not)."""
    flood = FloodVehicle(rate_hz)
    out.put(("port", flood.port))
    reported = 0
    while not stop.is_set():
        time.sleep(0.001)
        while reported < len(flood.disarm_rx_s):
            out.put(("disarm", flood.disarm_rx_s[reported]))
            reported += 1
    out.put(("sent", flood.sent))
    flood.close()


class FloodProcess:
    """The flood vehicle in a child process; ``disarm_rx_s`` fills as its reports arrive."""

    def __init__(self, rate_hz: float) -> None:
        import multiprocessing as mp

        ctx = mp.get_context("spawn")
        self.queue: Any = ctx.Queue()
        self.stop = ctx.Event()
        self.proc = ctx.Process(
            target=_serve_flood, args=(rate_hz, self.queue, self.stop), daemon=True
        )
        self.proc.start()
        kind, self.port = self.queue.get(timeout=120)
        self.disarm_rx_s: list[float] = []
        self.sent = 0
        self.rate_hz = rate_hz
        self._t0 = time.monotonic()
        threading.Thread(target=self._collect, daemon=True).start()

    def _collect(self) -> None:
        while True:
            try:
                kind, value = self.queue.get(timeout=0.5)
            except Exception:  # queue.Empty; keep polling until closed
                if not self.proc.is_alive():
                    return
                continue
            if kind == "disarm":
                self.disarm_rx_s.append(value)
            elif kind == "sent":
                self.sent = value
                return

    def close(self) -> None:
        self.stop.set()
        self.proc.join(timeout=10)


def phase_flood(browser: Any, rate_hz: float, clicks: int) -> dict[str, Any]:
    flood = FloodProcess(rate_hz)
    station = Station(
        StationConfig(
            connect_url=f"udpout:127.0.0.1:{flood.port}", record=False, record_dir=Path(mkdtemp())
        )
    )
    station.open_vehicle()
    server = GcsServer(station, port=0)
    try:
        page, _ = open_page(browser, server.url)
        n0, t0 = station.connection.samples_received, time.monotonic()
        fps = frame_rate(page)
        trips = ownership_round_trips(page, clicks)
        page.get_by_role("button", name="Take control").click()
        link = estop_to_link(page, flood.disarm_rx_s, clicks)
        link_locator = estop_to_link(page, flood.disarm_rx_s, clicks, how="locator")
        dt = time.monotonic() - t0
        result = {
            "odometry_msgs_per_s_streamed": flood.rate_hz,
            "telemetry_samples_per_s_received": round(
                (station.connection.samples_received - n0) / dt
            ),
            "page_frame_rate_hz": round(fps, 1),
            "click_to_page_round_trip_ms": stats_ms(trips),
            "click_to_command_on_link_ms": stats_ms(link),
            "playwright_locator_click_to_command_on_link_ms": stats_ms(link_locator),
        }
        page.close()
        return result
    finally:
        server.close()
        station.close()
        flood.close()


def runner_lateness(runner: Any, period_s: float) -> dict[str, Any]:
    """The flight's tick lateness (ms) and ticks late by more than 3 periods (the watchdog's HOLD)."""
    late = np.array([t.lateness_s for t in runner.history()]) * 1e3
    if not late.size:
        return {"n": 0}
    return {
        "n": int(late.size),
        "p50": round(float(np.percentile(late, 50)), 2),
        "p99": round(float(np.percentile(late, 99)), 2),
        "max": round(float(late.max()), 1),
        "over_3_periods": int((late > 3e3 * period_s).sum()),
    }


def phase_flight(browser: Any, clicks: int, realtime_priority: int | None) -> dict[str, Any]:
    station = Station(
        StationConfig(
            record=False,
            record_dir=Path(mkdtemp()),
            controller="baseline",
            gain_set="default",
            realtime_priority=realtime_priority,
        )
    )
    station.open_vehicle()
    server = GcsServer(station, port=0)
    sent: list[float] = []
    vehicle = station.connection.vehicle
    link = vehicle.link  # the ground station's MAVLink link (pymavlink backend)
    original_send = link.send

    def timed_send(msg: Any) -> None:
        original_send(msg)
        if msg.get_type() == "COMMAND_LONG" and msg.command == ARM_DISARM and msg.param1 == 0:
            sent.append(time.monotonic())

    link.send = timed_send
    preview_calls: list[float] = []
    original_preview = TrajectoryPanel._preview

    def timed_preview(self: Any) -> None:
        preview_calls.append(time.monotonic())
        original_preview(self)

    TrajectoryPanel._preview = timed_preview  # type: ignore[method-assign]
    try:
        page, received = open_page(browser, server.url)
        page.get_by_role("button", name="Take control").click()
        page.get_by_text("You hold control.").wait_for()
        idle_b0, idle_t0 = received["bytes"], time.monotonic()
        time.sleep(3.0)
        idle = (received["bytes"] - idle_b0) / (time.monotonic() - idle_t0)
        entry = station.store.add_profile("hover", hold_s=10.0)
        station.store.select(entry.entry_id)
        station.host.choose(ControllerChoice("baseline", "default"))
        page.get_by_role("tab", name="Control").click()
        page.get_by_role("button", name="Arm…").click()
        page.get_by_role("button", name="Confirm: ARM").click()
        deadline = time.monotonic() + 30
        while not station.connection.health().armed and time.monotonic() < deadline:
            time.sleep(0.05)
        page.get_by_role("button", name="Start").click()
        b0, f0, t0 = received["bytes"], received["frames"], time.monotonic()
        fps_flight = frame_rate(page)  # 3 s of the flight, the vehicle moving in the 3D view
        # clicks while it flies: a harmless button (Preview in 3D), press -> its server callback
        # (E-STOP would end the flight; the callback -> link part is measured after landing)
        page.get_by_role("tab", name="Trajectory").click()
        in_flight = press_latencies(
            page, "Preview in 3D", preview_calls, min(clicks, 10), pause_s=0.2
        )
        while (
            station.host.status().state not in ("DISARMED", "ABORTED")
            and time.monotonic() < t0 + 60
        ):
            time.sleep(0.1)
        flight_s = time.monotonic() - t0
        flight = (received["bytes"] - b0) / flight_s
        frames = (received["frames"] - f0) / flight_s
        status = station.host.status()
        lateness = runner_lateness(station.host.runner, 1.0 / station.host.rate_hz)
        clicks_ms = estop_to_link(page, sent, clicks)
        clicks_locator = estop_to_link(page, sent, clicks, how="locator")
        # the same with this browser's live 3D view off (software WebGL redraws are the cost)
        page.get_by_role("tab", name="Vehicle").click()
        page.get_by_label("Live 3D view").uncheck()
        time.sleep(1.0)
        clicks_3d_off = estop_to_link(page, sent, clicks)
        page.close()
        return {
            "flight_state": status.state,
            "flight_reason": status.reason,
            "flight_wall_s": round(flight_s, 1),
            "page_frame_rate_hz_flight": round(fps_flight, 1),
            "runner_realtime_priority": realtime_priority,
            "runner_tick_lateness_ms": lateness,
            "bytes_per_s_to_one_browser_flight": round(flight),
            "mib_per_s_to_one_browser_flight": round(flight / 2**20, 3),
            "ws_frames_per_s_flight": round(frames, 1),
            "bytes_per_s_to_one_browser_idle": round(idle),
            "click_to_server_callback_ms_in_flight": stats_ms(in_flight),
            "click_to_command_on_link_ms_after_landing": stats_ms(clicks_ms),
            "playwright_locator_click_to_command_on_link_ms": stats_ms(clicks_locator),
            "click_to_command_on_link_ms_live_3d_off": stats_ms(clicks_3d_off),
        }
    finally:
        TrajectoryPanel._preview = original_preview  # type: ignore[method-assign]
        link.send = original_send
        server.close()
        station.close()


def phase_hover_flights(browser: Any, n: int, hold_s: float) -> dict[str, Any]:
    station = Station(
        StationConfig(
            record=False, record_dir=Path(mkdtemp()), controller="baseline", gain_set="default"
        )
    )
    station.open_vehicle()
    server = GcsServer(station, port=0)
    host = station.host
    try:
        page, _ = open_page(browser, server.url)
        watcher, _ = open_page(browser, server.url)  # the second browser, watching
        page.get_by_role("button", name="Take control").click()
        page.get_by_text("You hold control.").wait_for()
        entry = station.store.add_profile("hover", hold_s=hold_s)
        station.store.select(entry.entry_id)
        page.get_by_role("tab", name="Control").click()
        late: list[float] = []
        ends: list[dict[str, str]] = []
        for _ in range(n):
            deadline = time.monotonic() + 30
            while not host.arm_check().ok and time.monotonic() < deadline:
                time.sleep(0.1)
            page.get_by_role("button", name="Arm…").click()
            page.get_by_role("button", name="Confirm: ARM").click()
            deadline = time.monotonic() + 30
            while host.status().state != "ARMED" and time.monotonic() < deadline:
                time.sleep(0.05)
            page.get_by_role("button", name="Start").click()
            deadline = time.monotonic() + 120
            while (
                host.status().state not in ("DISARMED", "ABORTED") and time.monotonic() < deadline
            ):
                time.sleep(0.1)
            s = host.status()
            ends.append({"state": s.state, "reason": s.reason})
            late += [t.lateness_s * 1e3 for t in host.runner.history()]
        watcher.close()
        page.close()
        arr = np.array(late)
        aborts = [e for e in ends if e["state"] != "DISARMED"]
        return {
            "flights": n,
            "hold_s": hold_s,
            "watchdog_aborts": len(aborts),
            "abort_reasons": [e["reason"] for e in aborts],
            "ticks": int(arr.size),
            "tick_lateness_ms_p50": round(float(np.percentile(arr, 50)), 2) if arr.size else None,
            "tick_lateness_ms_p99": round(float(np.percentile(arr, 99)), 2) if arr.size else None,
            "tick_lateness_ms_max": round(float(arr.max()), 1) if arr.size else None,
        }
    finally:
        server.close()
        station.close()


def phase_page_loads(browser: Any, n: int) -> dict[str, Any]:
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "groundstation"))
    from test_browser_charts import READ_CHARTS, blank_charts

    station = Station(StationConfig(record=False, record_dir=Path(mkdtemp())))
    station.open_vehicle()
    server = GcsServer(station, port=0)
    blank_loads, transient = 0, 0
    try:
        for _ in range(n):
            page = browser.new_page(viewport={"width": 1280, "height": 800})
            page.set_default_timeout(90_000)
            page.goto(server.url)
            page.wait_for_function(
                "() => Object.keys((window.__viserTestpoints || {}).uplots || {}).length >= 3",
                timeout=90_000,
            )
            time.sleep(1.5)
            reads = []
            for _ in range(3):
                reads.append(blank_charts(page.evaluate(READ_CHARTS)))
                time.sleep(0.3)
            blank_loads += all(reads)
            transient += any(reads) and not all(reads)
            page.close()
        return {
            "page_loads": n,
            "loads_with_a_blank_chart": blank_loads,
            "loads_blank_in_one_read_only": transient,
        }
    finally:
        server.close()
        station.close()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--flood-hz", type=float, default=2000.0, help="ODOMETRY messages per second in phase 1"
    )
    parser.add_argument("--clicks", type=int, default=10, help="clicks per latency figure")
    parser.add_argument(
        "--realtime-priority",
        type=int,
        default=None,
        metavar="N",
        help="fly phase 2 as 'qrbp gcs --realtime-priority N' (SCHED_FIFO; needs root)",
    )
    parser.add_argument(
        "--hover-flights", type=int, default=0, metavar="N", help="phase 3: N flights from the page"
    )
    parser.add_argument(
        "--hold-s", type=float, default=3.0, help="hover time of each phase-3 flight"
    )
    parser.add_argument(
        "--page-loads", type=int, default=0, metavar="N", help="phase 4: N page loads, charts read"
    )
    parser.add_argument(
        "--only-new", action="store_true", help="run phases 3 and 4 only (skip flood and flight)"
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    from playwright.sync_api import sync_playwright

    count_server_sends()
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path="/usr/bin/chromium", args=CHROMIUM_ARGS)
        try:
            result: dict[str, Any] = {}
            if not args.only_new:
                result["flood"] = phase_flood(browser, args.flood_hz, args.clicks)
                result["flight"] = phase_flight(browser, args.clicks, args.realtime_priority)
            if args.hover_flights:
                result["hover_flights"] = phase_hover_flights(
                    browser, args.hover_flights, args.hold_s
                )
            if args.page_loads:
                result["charts"] = phase_page_loads(browser, args.page_loads)
        finally:
            browser.close()
    result["targets"] = {
        "mib_per_s_to_one_browser_max": 0.5,
        "click_to_command_on_link_ms_max": 100,
        "hover_flights_watchdog_aborts_max": 0,
        "hover_flights_tick_lateness_ms_p99_max": 5.0,
        "charts_loads_with_a_blank_chart_max": 0,
    }
    if args.json:
        print(json.dumps(result))
    else:
        for phase, values in result.items():
            print(f"{phase}:")
            for k, v in values.items():
                print(f"  {k}: {v}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
