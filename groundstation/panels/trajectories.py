"""Trajectories: upload (CSV, QGC .plan, lab JSON), built-in profiles with parameters, preview, select.

Validation errors are shown in the page (and as a notification), with the reader's one-line message
naming file, row or field.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from typing import Any

import viser

from flight.errors import QrbpError
from groundstation.panels.common import ClientContext
from groundstation.panels.scene import ScenePanel
from groundstation.services.trajectories import TrajectoryEntry

NO_ENTRY = "(nothing loaded yet)"


def profile_parameters(name: str) -> dict[str, float]:
    """Numeric keyword parameters of a built-in profile and their defaults."""
    from flight.trajectory import profiles

    builder: Callable[..., Any] | None = {
        "hover": getattr(profiles, "hover_profile", None),
        "forward": getattr(profiles, "forward_profile", None),
    }.get(name)
    if builder is None:
        return {}
    out = {}
    for p in inspect.signature(builder).parameters.values():
        if isinstance(p.default, int | float) and not isinstance(p.default, bool):
            out[p.name] = float(p.default)
    return out


#: Unit suffixes of profile parameter names (longest first) and how they are shown.
UNIT_SUFFIXES = (
    ("_m_s2", "m/s²"),
    ("_m_s", "m/s"),
    ("_deg", "deg"),
    ("_rad", "rad"),
    ("_m", "m"),
    ("_s", "s"),
    ("_hz", "Hz"),
)


def parameter_label(name: str) -> str:
    """A profile parameter as the page shows it: ``climb_rate_m_s`` -> "Climb rate (m/s)"."""
    unit = ""
    for suffix, shown in UNIT_SUFFIXES:
        if name.endswith(suffix) and len(name) > len(suffix):
            name, unit = name[: -len(suffix)], shown
            break
    words = name.replace("_", " ").strip()
    text = words[:1].upper() + words[1:]
    return f"{text} ({unit})" if unit else text


def entry_label(e: TrajectoryEntry) -> str:
    return f"#{e.entry_id} {e.name}"


class TrajectoryPanel:
    def __init__(self, ctx: ClientContext, scene: ScenePanel) -> None:
        self.ctx = ctx
        self.scene = scene
        gui = ctx.client.gui
        store = ctx.station.store
        self.upload = gui.add_upload_button(
            "Upload trajectory file",
            icon=viser.Icon.UPLOAD,
            hint="CSV of time-stamped setpoints (# frame: NED|ENU), QGroundControl .plan, or lab JSON",
        )
        self.error = gui.add_markdown("", visible=False)
        names = list(store.profiles()) or ["hover"]
        self.profile = gui.add_dropdown(
            "Profile", names, initial_value="hover" if "hover" in names else names[0]
        )
        self.params_folder = gui.add_folder("Profile parameters")
        self.param_inputs: dict[str, Any] = {}
        self.add_profile = gui.add_button("Add profile", icon=viser.Icon.PLUS)
        self.library = gui.add_dropdown("Loaded", [NO_ENTRY], initial_value=NO_ENTRY)
        self.summary = gui.add_markdown("")
        self.preview_btn = gui.add_button("Preview in 3D", icon=viser.Icon.EYE)
        self.use_btn = gui.add_button(
            "Use for flight", icon=viser.Icon.PLANE_DEPARTURE, color="green"
        )
        self.selected = gui.add_markdown("**Selected for flight:** none")
        self._known: tuple[int, ...] = ()
        self._build_params()
        self.refresh()
        if store.selected is not None:  # the default trajectory: shown as the current entry
            self.library.value = entry_label(store.selected)  # type: ignore[misc]  # viser: settable
            self._show_summary()

        self.upload.on_upload(self._on_upload)
        self.profile.on_update(lambda _: self._build_params())
        self.add_profile.on_click(lambda _: self._guarded("add profile", self._add_profile))
        self.library.on_update(lambda _: self._show_summary())
        self.preview_btn.on_click(lambda _: self._preview())
        self.use_btn.on_click(lambda _: self._guarded("use trajectory", self._use))

    # ---------------------------------------------------------------- actions
    def _guarded(self, action: str, fn: Callable[[], None]) -> None:
        """Like ``ctx.act`` but a validation error also stays visible in the panel."""

        def run() -> None:
            try:
                fn()
            except QrbpError as err:
                self._show_error(str(err))
                raise
            self._show_error("")

        self.ctx.act(action, run)

    def _show_error(self, text: str) -> None:
        self.error.content = f"**Error:** {text}" if text else ""
        self.error.visible = bool(text)

    def _on_upload(self, event: Any) -> None:
        file = self.upload.value

        def add() -> None:
            entry = self.ctx.station.store.upload(file.name, file.content)
            self._after_add(entry)

        self._guarded("upload", add)

    def _build_params(self) -> None:
        for handle in self.param_inputs.values():
            handle.remove()
        self.param_inputs = {}
        with self.params_folder:
            for key, default in profile_parameters(self.profile.value).items():
                self.param_inputs[key] = self.ctx.client.gui.add_number(
                    parameter_label(key), default, step=0.1, hint=key
                )

    def _add_profile(self) -> None:
        params = {k: float(h.value) for k, h in self.param_inputs.items()}
        entry = self.ctx.station.store.add_profile(self.profile.value, **params)
        self._after_add(entry)

    def _after_add(self, entry: TrajectoryEntry) -> None:
        self.refresh()
        self.library.value = entry_label(entry)  # type: ignore[misc]  # viser: settable
        self._show_summary()
        self.scene.show_preview(entry.preview_ned_m)
        self.ctx.station.notices.info("Trajectory loaded", f"{entry.name}: {entry.summary}")

    def _current(self) -> TrajectoryEntry | None:
        for e in self.ctx.station.store.entries():
            if entry_label(e) == self.library.value:
                return e
        return None

    def _show_summary(self) -> None:
        e = self._current()
        self.summary.content = f"{e.kind}: {e.summary}" if e else ""

    def _preview(self) -> None:
        e = self._current()
        if e is not None:
            self.scene.show_preview(e.preview_ned_m)

    def _use(self) -> None:
        e = self._current()
        if e is None:
            from groundstation.services.errors import ActionRefused

            raise ActionRefused("no trajectory loaded: upload a file or add a profile first")
        self.ctx.station.store.select(e.entry_id)
        self.scene.show_preview(e.preview_ned_m)
        self.ctx.station.notices.info(
            "Trajectory selected", f"{e.name} will be flown on the next arm"
        )

    # ---------------------------------------------------------------- refresh
    def refresh(self) -> None:
        """Follow the store (other browsers add entries too)."""
        store = self.ctx.station.store
        entries = store.entries()
        ids = tuple(e.entry_id for e in entries)
        if ids != self._known:
            self._known = ids
            labels = [entry_label(e) for e in entries] or [NO_ENTRY]
            current = self.library.value
            self.library.options = labels
            if current in labels:
                self.library.value = current  # type: ignore[misc]  # viser: settable
        sel = store.selected
        text = (
            f"**Selected for flight:** {sel.name} ({sel.summary})"
            if sel
            else "**Selected for flight:** none"
        )
        if self.selected.content != text:
            self.selected.content = text
