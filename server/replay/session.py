"""One browser client's replay: its candidates, its clock, its GUI and its scene nodes.

Everything here lives in the client's own ``client.scene`` and ``client.gui``, so clients
never see each other's candidates or controls. A session is built on any viser ``SceneApi``
and ``GuiApi`` pair, which lets tests drive one on the server's own scene.
"""

from __future__ import annotations

import contextlib
import logging
import threading
from collections.abc import Callable, Sequence
from contextlib import AbstractContextManager
from typing import Literal

import numpy as np
import viser

from server.replay.assets import AssetCache
from server.replay.playback import (
    SPEEDS,
    Playback,
    ReplayItem,
    cost_markdown,
    parse_candidate_ids,
    speed_value,
)
from server.replay.scene import SceneCopy

logger = logging.getLogger(__name__)

IDLE_STATUS = "Enter candidate ids and press Load."
"""The status line until the first load (from the link's path, or the GUI) has finished."""

Layout = Literal["side by side", "ghosts"]
LAYOUTS: tuple[Layout, ...] = ("side by side", "ghosts")
LoadCandidate = Callable[[int], ReplayItem]


class ReplaySession:
    """The state and controls of one client's replay (thread safe)."""

    def __init__(
        self,
        scene: viser.SceneApi,
        gui: viser.GuiApi,
        *,
        load_candidate: LoadCandidate,
        assets: AssetCache,
        camera: viser.CameraHandle | None = None,
        atomic: Callable[[], AbstractContextManager[None]] = contextlib.nullcontext,
        root: str = "/replay",
    ) -> None:
        """Add the controls; nothing is loaded until :meth:`load`.

        Args:
            scene: Where the candidates are drawn (a client's ``client.scene``).
            gui: Where the controls go (a client's ``client.gui``).
            load_candidate: Candidate id to :class:`ReplayItem`; raises ``KeyError`` for an
                unknown id (any ``LookupError``, ``ValueError`` or ``OSError`` is shown to the
                client as the reason the candidates could not be loaded).
            assets: Shared per-task scene assets.
            camera: The client's camera, aimed at the candidates on load and moved by
                "follow"; ``None`` leaves it alone.
            atomic: Groups one step's pose updates so the browser draws them in one frame
                (``client.atomic``).
            root: Scene node under which the candidates are drawn.
        """
        self._scene, self._gui, self._camera, self._atomic = scene, gui, camera, atomic
        self._load_candidate, self._assets, self._root = load_candidate, assets, root
        self._lock = threading.RLock()
        self.items: list[tuple[int, ReplayItem]] = []
        self.copies: list[SceneCopy] = []
        self.layout: Layout = "side by side"
        self.playback = Playback(rows=1, dt=1.0)
        self.follow = False
        self._anchor: np.ndarray | None = None

        with gui.add_folder("Replay"):
            self._ids = gui.add_text("Candidates", "", hint="Candidate ids, e.g. 12 or 12, 15")
            self._load_button = gui.add_button("Load")
            self._layout = gui.add_dropdown("Layout", LAYOUTS, initial_value=self.layout)
            self._play = gui.add_button("Play")
            self._slider = gui.add_slider("Step", min=0, max=1, step=1, initial_value=0)
            self._speed = gui.add_dropdown("Speed", SPEEDS, initial_value="1x")
            self._loop = gui.add_checkbox("Loop", True)
            self._follow = gui.add_checkbox("Follow", False, hint="Camera follows candidate 1")
            self._costs = gui.add_markdown("")
            self._status = gui.add_markdown(IDLE_STATUS)
        self._load_button.on_click(lambda _: self._load_from_field())
        self._layout.on_update(lambda e: self.set_layout(e.target.value))
        self._play.on_click(lambda _: self.set_playing(not self.playback.playing))
        self._slider.on_update(lambda e: self.seek(int(e.target.value)))
        self._speed.on_update(lambda e: self.set_speed(speed_value(e.target.value)))
        self._loop.on_update(lambda e: self._set_loop(bool(e.target.value)))
        self._follow.on_update(lambda e: self._set_follow(bool(e.target.value)))

    @property
    def candidate_ids(self) -> tuple[int, ...]:
        with self._lock:
            return tuple(candidate_id for candidate_id, _ in self.items)

    @property
    def step(self) -> int:
        return self.playback.step

    @property
    def cost_text(self) -> str:
        """The markdown shown under the controls: each candidate's learned cost now."""
        return self._costs.content

    def _load_from_field(self) -> None:
        try:
            ids = parse_candidate_ids(self._ids.value)
        except ValueError as exc:
            self._status.content = f"**{exc}**"
            return
        self.load(ids)

    def load(self, candidate_ids: Sequence[int]) -> bool:
        """Show these candidates (all of one task); returns whether they were loaded.

        An unknown id, or candidates of different tasks, leave the current ones shown and
        put the reason in the status line.
        """
        ids = tuple(int(i) for i in candidate_ids)
        try:
            if not ids:
                raise ValueError("no candidate id given")
            items = [(i, self._load_candidate(i)) for i in ids]
            tasks = {item.task for _, item in items}
            if len(tasks) != 1:
                raise ValueError(f"candidates of one task only, got {sorted(tasks)}")
            asset = self._assets.get(items[0][1].task)
            for i, item in items:
                if asset.nq is not None and item.qpos.shape[1] != asset.nq:
                    raise ValueError(f"candidate {i}: qpos has {item.qpos.shape[1]} columns")
        except (LookupError, ValueError, OSError) as exc:
            logger.info("replay: cannot load %s: %s", ids, exc)
            self._status.content = f"**Cannot load {', '.join(map(str, ids))}:** {exc}"
            return False
        with self._lock:
            self.items = items
            self._ids.value = ", ".join(map(str, ids))
            self.playback = Playback(
                rows=max(item.rows for _, item in items),
                dt=items[0][1].dt,
                speed=speed_value(self._speed.value),
                loop=bool(self._loop.value),
            )
            self._slider.max = max(self.playback.rows - 1, 1)  # a slider needs min < max
            self._slider.value = 0
            self._redraw()
            if self._camera is not None:
                position, look_at = asset.camera()
                self._camera.look_at = look_at
                self._camera.position = position
            names = ", ".join(item.label or f"#{i}" for i, item in items)
            self._status.content = f"{items[0][1].task}: {names}"
        logger.info("replay: client shows candidates %s", ids)
        return True

    def _redraw(self) -> None:
        """Rebuild the scene nodes for the current items and layout."""
        for copy in self.copies:
            copy.remove()
        self.copies = []
        if not self.items:
            return
        asset = self._assets.get(self.items[0][1].task)
        ghosts = self.layout == "ghosts"
        for k, (_, item) in enumerate(self.items):
            offset = np.zeros(3) if ghosts else np.array([0.0, k * asset.spacing, 0.0])
            self.copies.append(
                asset.copy(
                    self._scene,
                    f"{self._root}/c{k}",
                    item.qpos,
                    offset=offset,
                    ghost=ghosts and k > 0,
                    static=not ghosts or k == 0,
                )
            )
        self._anchor = None
        self._show()

    def _show(self) -> None:
        step = self.playback.step
        with self._atomic():
            for copy in self.copies:
                copy.show(step)
        self._costs.content = cost_markdown(self.items, step)
        if self.follow and self._camera is not None and self.copies:
            anchor = self.copies[0].anchor(step)
            if self._anchor is not None:
                delta = anchor - self._anchor
                self._camera.look_at = np.asarray(self._camera.look_at) + delta
                self._camera.position = np.asarray(self._camera.position) + delta
            self._anchor = anchor

    def seek(self, step: int) -> None:
        """Show row ``step`` (clamped), as the slider does."""
        with self._lock:
            if self.playback.seek(step):
                self._show()
            self._slider.value = self.playback.step

    def set_playing(self, playing: bool) -> None:
        """Play or pause (the Play/Pause button); nothing plays before a load."""
        with self._lock:
            self.playback.playing = bool(playing) and bool(self.items)
            self._play.label = "Pause" if self.playback.playing else "Play"

    def set_speed(self, speed: float) -> None:
        """Play ``speed`` times real time (the task's ``dt`` per row)."""
        if not speed > 0:
            raise ValueError(f"speed must be positive, got {speed}")
        with self._lock:
            self.playback.speed = float(speed)

    def set_layout(self, layout: str) -> None:
        """``"side by side"`` (copies apart along ``y``) or ``"ghosts"`` (see-through overlay)."""
        if layout not in LAYOUTS:
            raise ValueError(f"layout must be one of {LAYOUTS}, got {layout!r}")
        with self._lock:
            if layout != self.layout:
                self.layout = layout  # type: ignore[assignment]
                self._layout.value = layout
                self._redraw()

    def _set_loop(self, loop: bool) -> None:
        with self._lock:
            self.playback.loop = loop

    def _set_follow(self, follow: bool) -> None:
        with self._lock:
            self.follow, self._anchor = follow, None

    def tick(self, seconds: float) -> None:
        """Let ``seconds`` of wall time pass (called by the server's clock)."""
        with self._lock:
            was_playing = self.playback.playing
            if self.playback.advance(seconds):
                self._show()
                self._slider.value = self.playback.step
            if was_playing and not self.playback.playing:
                self._play.label = "Play"

    def close(self) -> None:
        """Remove the candidates' nodes (the client's GUI goes with its connection)."""
        with self._lock:
            for copy in self.copies:
                copy.remove()
            self.copies = []
