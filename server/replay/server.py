"""``ReplayServer``: the viser server of the 3D replay, one :class:`ReplaySession` per client.

A browser opens ``http://HOST:PORT/`` and picks candidates in the GUI, or opens
:meth:`ReplayServer.url_for` ``([12, 15])``, i.e.
``http://HOST:PORT/?websocket=ws://HOST:PORT/candidates/12,15``: viser's page connects its
websocket to the URL in its ``websocket`` parameter, and the path of that websocket says which
candidates the client asked for. The server binds to 127.0.0.1 unless told otherwise, and
viser's share tunnel (a public URL through share.viser.studio) is refused, also when a
client's page asks for it.

Who may see what: with ``require_grant`` (the default, and what the app uses) a client sees
only candidates its grant allows. :meth:`ReplayServer.grant` issues one (a random token that
lives an hour, kept in memory) for a check such as "this labeler may see this candidate's run",
and :meth:`ReplayServer.url_for` puts it in the websocket path:
``ws://HOST:PORT/g/<grant>/candidates/12,15``. A client without a valid grant, or asking for a
candidate its grant does not cover, is told the candidate is unknown.
"""

from __future__ import annotations

import ipaddress
import logging
import secrets
import threading
import time
from collections.abc import Callable, Sequence
from types import TracebackType
from typing import Self

import viser

from server.replay.assets import AssetCache
from server.replay.playback import ReplayItem, parse_candidate_ids
from server.replay.session import LoadCandidate, ReplaySession

logger = logging.getLogger(__name__)

CANDIDATES_PATH = "/candidates/"
"""Websocket path prefix that names a client's candidates: ``/candidates/12,15``."""
GRANT_PATH = "/g/"
"""Websocket path prefix that carries a client's grant: ``/g/<grant>/candidates/12,15``."""
GRANT_TTL_S = 3600.0

CanSee = Callable[[int], bool]
"""Whether a client may see a candidate (by id)."""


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
        require_grant: bool = True,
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
            require_grant: Show a client only what its grant (:meth:`grant`) allows; off,
                any client may load any candidate by id.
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
        self.require_grant = require_grant
        self._grants: dict[str, tuple[CanSee, float]] = {}

    def grant(self, can_see: CanSee, ttl_s: float = GRANT_TTL_S) -> str:
        """A new grant: clients connecting with it see the candidates ``can_see`` allows."""
        token = secrets.token_urlsafe(24)
        now = time.monotonic()
        with self._lock:
            self._grants = {k: v for k, v in self._grants.items() if v[1] > now}
            self._grants[token] = (can_see, now + ttl_s)
        return token

    def _can_see(self, grant: str | None) -> CanSee:
        if grant is None:
            return (lambda _: False) if self.require_grant else (lambda _: True)
        with self._lock:
            found = self._grants.get(grant)
        if found is None or found[1] < time.monotonic():
            logger.info("replay: a client came with an unknown or expired grant")
            return lambda _: False
        return found[0]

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

    def url_for(self, candidate_ids: Sequence[int], grant: str | None = None) -> str:
        """The URL of a page that opens on these candidates (side by side), with a grant."""
        ids = ",".join(str(int(i)) for i in candidate_ids)
        path = (f"{GRANT_PATH}{grant}" if grant else "") + (
            f"{CANDIDATES_PATH}{ids}" if ids else ""
        )
        return f"{self.url}?websocket=ws://{self.host}:{self.port}{path or '/'}"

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

    def _requested(self, client: viser.ClientHandle) -> tuple[str | None, tuple[int, ...]]:
        """The grant and the candidate ids in the client's websocket path."""
        # viser 1.1.1 has no public accessor for the websocket's request path; it keeps
        # the connection in a private table. Guarded: without it, clients use the GUI.
        try:
            connections = self._server._websock_server._live_connections  # type: ignore[union-attr]
            path = str(connections[client.client_id].request.path)
        except (AttributeError, KeyError):
            return None, ()
        return parse_path(path)

    def _on_connect(self, client: viser.ClientHandle) -> None:
        grant, ids = self._requested(client)
        can_see = self._can_see(grant)

        def load_candidate(candidate_id: int) -> ReplayItem:
            if not can_see(candidate_id):  # the same answer as for an unknown id
                raise LookupError(f"no candidate {candidate_id} that this link may show")
            return self._load_candidate(candidate_id)

        session = ReplaySession(
            client.scene,
            client.gui,
            load_candidate=load_candidate,
            assets=self.assets,
            camera=client.camera,
            atomic=client.atomic,
        )
        with self._lock:
            self._sessions[client.client_id] = session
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


def parse_path(path: str) -> tuple[str | None, tuple[int, ...]]:
    """``/g/<grant>/candidates/12,15`` -> ``(grant, (12, 15))``; either part may be missing."""
    path = path.partition("?")[0]
    grant = None
    if path.startswith(GRANT_PATH):
        grant, _, rest = path[len(GRANT_PATH) :].partition("/")
        grant, path = grant or None, "/" + rest
    if not path.startswith(CANDIDATES_PATH):
        return grant, ()
    try:
        return grant, parse_candidate_ids(path)
    except ValueError:
        logger.info("replay: ignoring the request path %r", path)
        return grant, ()


__all__ = ["CANDIDATES_PATH", "GRANT_PATH", "ReplayItem", "ReplayServer", "parse_path"]
