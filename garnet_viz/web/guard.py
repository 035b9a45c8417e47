"""Who the page's server answers: a request must name this server as its Host, come from
this page's own origin where a browser says where it comes from, and belong to the session.

The session is the token of the printed link (``/?token=...``, as Jupyter's). The page's
answer to that link sets it as a cookie (HttpOnly: the page's script never holds it;
SameSite=Strict: no other site's page sends it; named with the port, since browsers do
not keep cookies apart by port), and the page then drops the token from its address. Every
later request, the viewer's included (its recordings, frames and its gRPC-web stream,
which can carry no header of ours), brings the cookie; a script sends the token in the
``X-Garnet-Token`` header instead. A request that the cookie alone vouches for and that
changes something (a POST) must carry this page's Origin, which browsers always send with
one: a page of another port of the same host (the same site, to a cookie) cannot make it.
The viewer fetches a recording without the cookie: the page gives it a key for those
addresses alone (``Access.recordings``).

Bound to loopback, a request must also name the server by one of this machine's names
(DNS rebinding). The token may be switched off there, and only there.
"""

from __future__ import annotations

import re
import secrets
from dataclasses import dataclass, field
from http import HTTPStatus
from http.cookies import CookieError, SimpleCookie
from urllib.parse import parse_qs, unquote

from garnet_viz.errors import UsageError
from garnet_viz.viz.sinks import is_loopback
from garnet_viz.web.errors import RequestError, bad
from garnet_viz.web.limits import send_json

TOKEN_HEADER = "X-Garnet-Token"
TOKEN_ENV = "GARNET_VIZ_TOKEN"
HOST_NAME = re.compile(r"[A-Za-z0-9.\-]+(:[0-9]+)?|\[[0-9A-Fa-f:.]+\](:[0-9]+)?")
GIVEN_TOKEN = re.compile(r"[A-Za-z0-9._~-]{16,256}")
PAGE_PATHS = ("/", "/index.html")  # where the printed link's ?token= opens a session
SESSION, OPENS, RECORDING = "session", "opens", "recording"  # how a request is let in


def same_token(given: str | None, token: str) -> bool:
    """Whether ``given`` is ``token``, compared in constant time; text that is not ASCII
    (a header's odd bytes, a path's escapes) is simply not the token."""
    return given is not None and given.isascii() and secrets.compare_digest(given, token)


def session_token(given: str | None, bind: str) -> str | None:
    """The session's token: ``given`` (an option, else ``$GARNET_VIZ_TOKEN``), a new
    random one when neither is set, or None for no token: ``""``, on loopback only."""
    if given is None:
        return secrets.token_urlsafe(24)
    if given == "":
        if not is_loopback(bind):
            raise UsageError(
                f"--token '': a server bound to {bind} is reached from other machines "
                "and needs a token; bind 127.0.0.1 to go without one"
            )
        return None
    if not GIVEN_TOKEN.fullmatch(given):
        raise UsageError(
            "--token: give 16 to 256 characters of A-Z, a-z, 0-9 and ._~- (it travels in a "
            "link and a cookie)"
        )
    return given


@dataclass(frozen=True)
class Access:
    """The checks of one server: its token (None: none asked), its port, the Hosts it
    answers to (None: any name of the machine, bound beyond loopback), and the key of its
    recordings' addresses (``/rrd/KEY/NAME.rrd``): the viewer fetches a recording with no
    cookie, so the page, which only the session gets, gives it this key, which opens
    those recordings and nothing else."""

    token: str | None
    port: int
    hosts: frozenset[str] | None
    recordings: str = field(default_factory=lambda: secrets.token_urlsafe(18))

    @classmethod
    def of(cls, token: str | None, bind: str, port: int) -> Access:
        names = {"127.0.0.1", "localhost", f"[{bind}]" if ":" in bind else bind}
        hosts = frozenset(f"{n}:{port}" for n in names) if is_loopback(bind) else None
        return cls(token, port, hosts)

    @property
    def cookie(self) -> str:
        """The session cookie's name, with the port in it."""
        return f"garnet_viz_{self.port}"

    def set_cookie(self, secure: bool) -> bytes:
        """The ``Set-Cookie`` value that opens the session in a browser."""
        flags = "; Secure" if secure else ""
        return f"{self.cookie}={self.token}; Path=/; HttpOnly; SameSite=Strict{flags}".encode()

    def check(self, scope: dict) -> str:
        """Refuse (``RequestError``) a request this server does not answer; else say how
        it is let in: ``SESSION``, ``OPENS`` (the printed link: its answer sets the
        cookie) or ``RECORDING`` (a recording's address with the key)."""
        headers = _headers(scope)
        path, query = decoded(scope)
        host = _one(headers, b"host")
        if host is None or not HOST_NAME.fullmatch(host) or (self.hosts and host not in self.hosts):
            raise RequestError(HTTPStatus.FORBIDDEN, f"unexpected Host {host!r}")
        origin = _one(headers, b"origin")
        own = f"{scope.get('scheme', 'http')}://{host}"
        if origin is not None and origin != own:
            raise RequestError(HTTPStatus.FORBIDDEN, f"cross-origin request from {origin!r}")
        reading = scope["method"] in ("GET", "HEAD")
        key, _, name = path.removeprefix("/rrd/").partition("/")
        if path.startswith("/rrd/") and name and reading and same_token(key, self.recordings):
            return RECORDING
        if self.token is None:
            return SESSION
        if same_token(_one(headers, TOKEN_HEADER.lower().encode()), self.token):
            return SESSION
        if same_token(self._cookie(headers), self.token):
            if not reading and origin is None:
                raise RequestError(HTTPStatus.FORBIDDEN, "a change that names no Origin")
            return SESSION
        linked = query.get("token", [None])
        if path in PAGE_PATHS and reading and same_token(linked[-1], self.token):
            return OPENS
        raise RequestError(HTTPStatus.FORBIDDEN, "missing or wrong session token")

    def _cookie(self, headers: list[tuple[bytes, bytes]]) -> str | None:
        jar = SimpleCookie()
        for name, value in headers:
            if name == b"cookie":
                try:
                    jar.load(value.decode("latin-1"))
                except CookieError:
                    continue
        morsel = jar.get(self.cookie)
        return None if morsel is None else morsel.value


def _headers(scope: dict) -> list[tuple[bytes, bytes]]:
    return scope.get("headers", [])


def _one(headers: list[tuple[bytes, bytes]], name: bytes) -> str | None:
    """The request's one ``name`` header (lower-case), or None; sent twice, refused."""
    values = [v for k, v in headers if k == name]
    if len(values) > 1:
        raise bad(f"more than one {name.decode()} header")
    return values[0].decode("latin-1") if values else None


def decoded(scope: dict) -> tuple[str, dict[str, list[str]]]:
    """The request's path and query, both decoded strictly (uvicorn's path replaces
    escapes of no UTF-8 text); odd ones are refused."""
    try:
        raw = scope.get("raw_path") or scope["path"].encode()
        path = unquote(raw.decode("ascii"), errors="strict")
        query = parse_qs(scope.get("query_string", b"").decode("ascii"), errors="strict")
    except (UnicodeDecodeError, ValueError) as err:
        raise bad(f"the path does not decode: {err}") from None
    return path, query


class Guarded:
    """ASGI middleware: ``Access.check`` before anything is served; a refusal is answered
    with its status and reason, the session's opening sets the cookie, and a recording's
    address with the key is served as the recording's plain one."""

    def __init__(self, app, access: Access) -> None:  # noqa: ANN001 (an ASGI app)
        self.app, self.access = app, access

    async def __call__(self, scope, receive, send) -> None:  # noqa: ANN001 (ASGI)
        if scope["type"] == "lifespan":
            await self.app(scope, receive, send)
            return
        if scope["type"] != "http":  # none is served (uvicorn here speaks no WebSocket)
            return
        try:
            verdict = self.access.check(scope)
        except RequestError as err:
            await send_json(send, err.status, {"error": str(err)})
            return
        if verdict == RECORDING:  # served as /rrd/NAME, the key checked and dropped
            name = scope["path"].removeprefix("/rrd/").partition("/")[2]
            raw = scope.get("raw_path", b"").removeprefix(b"/rrd/").partition(b"/")[2]
            scope = {**scope, "path": f"/rrd/{name}", "raw_path": b"/rrd/" + raw}
        if verdict != OPENS:
            await self.app(scope, receive, send)
            return
        cookie = self.access.set_cookie(secure=scope.get("scheme") == "https")

        async def with_cookie(message: dict) -> None:
            if message["type"] == "http.response.start":
                message = {**message, "headers": [*message["headers"], (b"set-cookie", cookie)]}
            await send(message)

        await self.app(scope, receive, with_cookie)
