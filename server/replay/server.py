"""``ReplayServer``: the viser server of the 3D replay, one :class:`ReplaySession` per client.

A browser opens ``http://HOST:PORT/`` and picks candidates in the GUI, or opens
:meth:`ReplayServer.url_for` ``([12, 15])``, i.e.
``http://HOST:PORT/?websocket=ws://HOST:PORT/candidates/12,15``: viser's page connects its
websocket to the URL in its ``websocket`` parameter, and the path of that websocket says which
candidates the client asked for. The server binds to 127.0.0.1 unless told otherwise, and
viser's share tunnel (a public URL through share.viser.studio) is refused, also when a
client's page asks for it.
"""

from __future__ import annotations

import ipaddress
import logging
import threading
import time
from collections.abc import Sequence
from types import TracebackType
from typing import Self

import viser

from server.replay.assets import AssetCache
from server.replay.playback import ReplayItem, parse_candidate_ids
from server.replay.session import LoadCandidate, ReplaySession

logger = logging.getLogger(__name__)

CANDIDATES_PATH = "/candidates/"
"""Websocket path prefix that names a client's candidates: ``/candidates/12,15``."""


class _LocalViserServer(viser.ViserServer):
    """A viser server that never opens its share tunnel."""

    def request_share_url(self, verbose: bool = True) -> None:
        # Called by viser for a client's ShareUrlRequest message too (looked up on self).
        logger.warning("replay: refused a request for a public share URL")
        return None

    def disconnect_share_url(self) -> None:
        return None


def _is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


class ReplayServer:
    """The 3D replay of stored candidates; a context manager (start on enter, stop on exit)."""

    def __init__(
        self,
        host: str = "127.0.0.1",
        port: int = 8081,
        *,
        load_candidate: LoadCandidate,
        tick_hz: float = 30.0,
        assets: AssetCache | None = None,
    ) -> None:
        """Configure; nothing listens before ``__enter__``.

        Args:
            host: Interface to bind; loopback by default (anything else is logged).
            port: Port to bind; 0 picks a free one. viser moves to the next free port when
                this one is taken, so read :attr:`port` after entering.
            load_candidate: Candidate id to :class:`ReplayItem` (called in viser's worker
                threads; raise ``KeyError`` for an unknown id).
            tick_hz: How often the playback clock advances every playing client.
            assets: Per-task scene assets; a fresh cache by default.
        """
        if not tick_hz > 0:
            raise ValueError(f"tick_hz must be positive, got {tick_hz}")
        self.host, self._requested_port = host, port
        self._load_candidate = load_candidate
        self._tick_s = 1.0 / tick_hz
        self.assets = assets if assets is not None else AssetCache()
        self._server: _LocalViserServer | None = None
        self._sessions: dict[int, ReplaySession] = {}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._clock: threading.Thread | None = None

    @property
    def port(self) -> int:
        """The port actually bound (only while running)."""
        if self._server is None:
            raise RuntimeError("the replay server is not running")
        return self._server.get_port()

    @property
    def url(self) -> str:
        """The page's URL, where a client chooses candidates in the GUI."""
        return f"http://{self.host}:{self.port}/"

    def url_for(self, candidate_ids: Sequence[int]) -> str:
        """The URL of a page that opens on these candidates (side by side)."""
        ids = ",".join(str(int(i)) for i in candidate_ids)
        return f"{self.url}?websocket=ws://{self.host}:{self.port}{CANDIDATES_PATH}{ids}"

    def sessions(self) -> dict[int, ReplaySession]:
        """The connected clients' sessions by viser client id (a snapshot)."""
        with self._lock:
            return dict(self._sessions)

    def __enter__(self) -> Self:
        if not _is_loopback(self.host):
            logger.warning("replay: binding to %s, reachable from other machines", self.host)
        server = _LocalViserServer(host=self.host, port=self._requested_port, verbose=False)
        self._server = server
        server.gui.configure_theme(show_share_button=False)
        server.on_client_connect(self._on_connect)
        server.on_client_disconnect(self._on_disconnect)
        self._stop.clear()
        self._clock = threading.Thread(target=self._run_clock, name="replay-clock", daemon=True)
        self._clock.start()
        logger.info("replay: listening on %s", self.url)
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def close(self) -> None:
        """Stop the clock and the server; safe to call twice."""
        self._stop.set()
        if self._clock is not None:
            self._clock.join(timeout=5.0)
            self._clock = None
        if self._server is not None:
            self._server.stop()
            self._server = None
            logger.info("replay: stopped")
        with self._lock:
            self._sessions.clear()

    def _requested_ids(self, client: viser.ClientHandle) -> tuple[int, ...]:
        # viser 1.1.1 has no public accessor for the websocket's request path; it keeps
        # the connection in a private table. Guarded: without it, clients use the GUI.
        try:
            connections = self._server._websock_server._live_connections  # type: ignore[union-attr]
            path = str(connections[client.client_id].request.path)
        except (AttributeError, KeyError):
            return ()
        path = path.partition("?")[0]
        if not path.startswith(CANDIDATES_PATH):
            return ()
        try:
            return parse_candidate_ids(path)
        except ValueError:
            logger.info("replay: ignoring the request path %r", path)
            return ()

    def _on_connect(self, client: viser.ClientHandle) -> None:
        session = ReplaySession(
            client.scene,
            client.gui,
            load_candidate=self._load_candidate,
            assets=self.assets,
            camera=client.camera,
            atomic=client.atomic,
        )
        with self._lock:
            self._sessions[client.client_id] = session
        ids = self._requested_ids(client)
        logger.info("replay: client %d connected, asking for %s", client.client_id, ids or "-")
        if ids:
            session.load(ids)

    def _on_disconnect(self, client: viser.ClientHandle) -> None:
        # The client's scene and GUI went with its connection; only forget the session.
        with self._lock:
            self._sessions.pop(client.client_id, None)
        logger.info("replay: client %d disconnected", client.client_id)

    def _run_clock(self) -> None:
        last = time.monotonic()
        while not self._stop.wait(self._tick_s):
            now = time.monotonic()
            elapsed, last = now - last, now
            for client_id, session in self.sessions().items():
                try:
                    session.tick(elapsed)
                except Exception:  # one broken client must not stop the others' clocks
                    logger.exception("replay: clock tick failed for client %d", client_id)


__all__ = ["CANDIDATES_PATH", "ReplayItem", "ReplayServer"]
