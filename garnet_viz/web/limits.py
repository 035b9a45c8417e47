"""How much the page's server takes on at once, and for how long: uvicorn's HTTP/1.1
connection (h11) with a deadline for a whole request head and a cap on each client's
connections, and an ASGI middleware that answers 503 at once beyond a bound of requests
served together.

Written here because uvicorn has neither: its only timeout is for an idle keep-alive
connection, and its ``limit_concurrency`` counts open connections, so clients that open
connections and send a byte now and then hold every place until they close. Here a
connection that has not sent its request line and headers within ``Limits.head_s`` of
opening (or of its previous answer) gets 408 and is closed; a client past its share of
connections loses its own oldest one still waiting to send a request, never another
client's, and a full server its oldest waiting one; and only requests whose head has
arrived count against ``Limits.requests``.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from http import HTTPStatus

import anyio
import h11
from uvicorn.protocols.http.h11_impl import H11Protocol

from garnet_viz.web.errors import RequestError, bad


@dataclass(frozen=True)
class Limits:
    """The server's bounds (defaults for a page a few people open)."""

    requests: int = 32  # requests served at once (the page itself sends a few together)
    streams: int = 8  # the viewer's proxied streams open at once (one per open page)
    connections: int = 512  # open connections in all
    per_client: int = 64  # open connections of one client address
    head_s: float = 10.0  # for a request's line and headers to arrive
    body_s: float = 10.0  # for its body to arrive, once its head has
    body_bytes: int = 1 << 20  # the largest body a call may send
    keep_alive_s: int = 5  # an idle connection between requests
    backlog: int = 1024  # connections the system queues before they are accepted


def raw_answer(status: int, reason: str, error: str) -> bytes:
    """A whole HTTP/1.1 answer with a JSON ``{"error": ...}`` body that closes the
    connection: for a connection no request of which reached the application."""
    body = json.dumps({"error": error}).encode()
    head = (
        f"HTTP/1.1 {status} {reason}\r\nContent-Type: application/json\r\n"
        f"Content-Length: {len(body)}\r\nConnection: close\r\n"
    )
    if status == 503:
        head += "Retry-After: 1\r\n"
    return (head + "\r\n").encode() + body


class Clients:
    """The open connections of the server, by client address (shared by its protocols)."""

    def __init__(self, limits: Limits) -> None:
        self.limits = limits
        self.by_address: dict[str, set[GuardedProtocol]] = {}

    def total(self) -> int:
        return sum(len(c) for c in self.by_address.values())

    def add(self, connection: GuardedProtocol) -> bool:
        """Count a new connection in; False where every place is held by a connection
        whose request is being served (the new one is then to be refused). A client at
        its share first loses its own oldest connection still waiting to send a request;
        a full server, the oldest such connection of any client."""
        own = self.by_address.setdefault(connection.address, set())
        if len(own) >= self.limits.per_client and not self._drop_oldest(own):
            return False
        if self.total() >= self.limits.connections:
            every = set().union(*self.by_address.values())
            if not self._drop_oldest(every):
                return False
        self.by_address.setdefault(connection.address, set()).add(connection)
        return True

    def _drop_oldest(self, connections: set[GuardedProtocol]) -> bool:
        """Refuse and forget the oldest of ``connections`` still waiting for its request;
        False where none is waiting."""
        waiting = [c for c in connections if c.waiting_since is not None]
        if not waiting:
            return False
        oldest = min(waiting, key=lambda c: c.waiting_since)
        oldest.refuse(503, "busy: too many connections at once; the oldest idle one goes")
        self.remove(oldest)
        oldest.counted = False
        return True

    def remove(self, connection: GuardedProtocol) -> None:
        own = self.by_address.get(connection.address)
        if own is not None:
            own.discard(connection)
            if not own:
                del self.by_address[connection.address]


class GuardedProtocol(H11Protocol):
    """uvicorn's h11 connection with a deadline for each request's head and a client's
    share of connections (``Clients``); built by ``protocol_for``."""

    clients: Clients  # set on the subclass ``protocol_for`` makes
    LINGER_S = 1.0  # a refused connection waits this long for the request it sent

    def connection_made(self, transport) -> None:  # noqa: ANN001 (asyncio's transport)
        super().connection_made(transport)
        self.address = self.client[0] if self.client else "?"
        self.waiting_since: float | None = None
        self._deadline = self._closer = None
        self.counted = self.refusing = False
        if not self.clients.add(self):
            self.refuse(503, "busy: too many connections at once; try again")
            return
        self.counted = True
        self._wait_for_request()

    def connection_lost(self, exc: Exception | None) -> None:
        self._cancel_deadline()
        if self._closer is not None:
            self._closer.cancel()
        if self.counted:
            self.clients.remove(self)
        super().connection_lost(exc)

    def data_received(self, data: bytes) -> None:
        if self.refusing:  # its request is read now: closing resets nothing the client needs
            self.transport.close()
            return
        super().data_received(data)
        if self.conn.their_state is not h11.IDLE:  # the request's head has come
            self.waiting_since = None
            self._cancel_deadline()

    def on_response_complete(self) -> None:
        super().on_response_complete()
        if not self.transport.is_closing() and self.conn.their_state is h11.IDLE:
            self._wait_for_request()

    def _wait_for_request(self) -> None:
        self._cancel_deadline()
        self.waiting_since = time.monotonic()
        self._deadline = self.loop.call_later(self.clients.limits.head_s, self._head_late)

    def _cancel_deadline(self) -> None:
        if self._deadline is not None:
            self._deadline.cancel()
            self._deadline = None

    def _head_late(self) -> None:
        self._deadline = None
        if self.conn.their_state is h11.IDLE:
            limit = self.clients.limits.head_s
            self.refuse(408, f"the request did not arrive within {limit:g} s")

    def refuse(self, status: int, why: str) -> None:
        """Answer a connection whose request has not come (yet) with ``status`` and close
        it, once what it sent is read (or after ``LINGER_S``), so that the client reads
        the answer instead of a reset."""
        self._cancel_deadline()
        self.waiting_since = None
        if self.refusing or self.transport.is_closing():
            return
        self.refusing = True
        reason = "Request Timeout" if status == 408 else "Service Unavailable"
        self.transport.write(raw_answer(status, reason, why))
        self._closer = self.loop.call_later(self.LINGER_S, self.transport.close)


def protocol_for(limits: Limits) -> type[GuardedProtocol]:
    """A connection class for one server: its own table of clients."""
    return type("PageProtocol", (GuardedProtocol,), {"clients": Clients(limits)})


class Bounded:
    """ASGI middleware: at most ``most`` requests are served at once (those ``exempt``
    says of have a bound of their own); the next one is answered 503 at once, with
    ``Retry-After``, so that a flood gets quick refusals instead of a queue."""

    def __init__(self, app, most: int, exempt: Callable[[dict], bool]) -> None:  # noqa: ANN001
        self.app, self.most, self.exempt, self.busy = app, most, exempt, 0

    async def __call__(self, scope, receive, send) -> None:  # noqa: ANN001 (ASGI)
        if scope["type"] != "http" or self.exempt(scope):
            await self.app(scope, receive, send)
            return
        if self.busy >= self.most:
            await send_json(send, 503, {"error": "busy: too many requests at once; try again"})
            return
        self.busy += 1
        try:
            await self.app(scope, receive, send)
        finally:
            self.busy -= 1


async def send_json(send, status: int, data: dict, headers: list | None = None) -> None:  # noqa: ANN001
    """A whole JSON answer through ASGI ``send`` (no-store, as every answer here)."""
    body = json.dumps(data, allow_nan=False).encode()
    extra = [(b"retry-after", b"1")] if status == 503 else []
    if status >= 400:  # a refused client's connection is not kept for more
        extra.append((b"connection", b"close"))
    await send(
        {
            "type": "http.response.start",
            "status": status,
            "headers": [
                (b"content-type", b"application/json"),
                (b"content-length", str(len(body)).encode()),
                (b"cache-control", b"no-store"),
                *extra,
                *(headers or []),
            ],
        }
    )
    await send({"type": "http.response.body", "body": body})


async def read_body(scope, receive, limits: Limits, *, most: int | None = None) -> bytes:  # noqa: ANN001
    """A request's whole body: sent with a Content-Length (411 without, 413 past
    ``most`` bytes, ``limits.body_bytes`` by default), within ``limits.body_s`` (408)."""
    most = limits.body_bytes if most is None else most
    headers = dict(scope["headers"])  # h11 has refused a request with two lengths
    if b"transfer-encoding" in headers:
        raise RequestError(HTTPStatus.LENGTH_REQUIRED, "send the body with a Content-Length")
    length = headers.get(b"content-length", b"0")
    if not length.isdigit():
        raise bad(f"bad Content-Length {length!r}")
    if int(length) > most:
        raise RequestError(HTTPStatus.REQUEST_ENTITY_TOO_LARGE, "request too large")
    chunks, size, more = [], 0, int(length) > 0
    with anyio.move_on_after(limits.body_s) as late:
        while more:
            message = await receive()
            if message["type"] == "http.disconnect":
                raise RequestError(HTTPStatus.BAD_REQUEST, "the client went away")
            chunks.append(message.get("body", b""))
            size += len(chunks[-1])
            more = message.get("more_body", False) and size <= most
    if late.cancelled_caught:
        raise RequestError(HTTPStatus.REQUEST_TIMEOUT, "the request's body did not arrive")
    if size > most:
        raise RequestError(HTTPStatus.REQUEST_ENTITY_TOO_LARGE, "request too large")
    return b"".join(chunks)
