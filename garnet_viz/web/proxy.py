"""The viewer's one call to its gRPC server, served on the page's own port: the page gives
the viewer ``rerun+http://<the page's host:port>/proxy``, so the viewer asks the page's
server, with the page's cookie, and this forwards the call to Rerun's gRPC server, which
listens on 127.0.0.1 only (it has no authentication of its own, and answers CORS only for
local origins).

The call is gRPC-web over HTTP/1.1 (``POST /rerun.sdk_comms.v1alpha1.MessageProxyService/
ReadMessages``, an empty 5-byte frame up, one endless chunked stream down); it is the only
one forwarded. The answer streams chunk by chunk with bounded buffers: a chunk is read from
upstream only once the browser's connection has taken the last one (uvicorn's flow
control), and a browser that goes away closes the upstream stream.
"""

from __future__ import annotations

from http import HTTPStatus
from urllib.parse import urlsplit

import anyio
import httpx

from garnet_viz.viz.sinks import is_loopback
from garnet_viz.web.errors import RequestError
from garnet_viz.web.limits import Limits, read_body, send_json

READ_MESSAGES = "/rerun.sdk_comms.v1alpha1.MessageProxyService/ReadMessages"
GRPC_WEB = (b"application/grpc-web+proto", b"application/grpc-web")
UP = (b"content-type", b"accept", b"x-grpc-web", b"x-user-agent", b"grpc-timeout")
DOWN = (b"content-type", b"grpc-status", b"grpc-message", b"grpc-encoding")
CALL_BYTES = 64 * 1024  # the viewer's request is 5 bytes


def upstream_of(grpc_url: str) -> str:
    """The plain-HTTP address of the gRPC server of ``rerun+http://HOST:PORT/proxy``,
    refused unless it is on loopback."""
    parts = urlsplit(grpc_url)
    if parts.hostname is None or parts.port is None or not is_loopback(parts.hostname):
        raise ValueError(f"{grpc_url}: the viewer's gRPC server must listen on loopback")
    return f"http://{parts.hostname}:{parts.port}"


class ViewerProxy:
    """ASGI app for ``READ_MESSAGES``: at most ``limits.streams`` open at once; the session
    and Origin are checked before it (``guard.Guarded``)."""

    def __init__(self, upstream: str, limits: Limits) -> None:
        self.upstream, self.limits = upstream, limits
        self.open = 0
        self.client: httpx.AsyncClient | None = None

    async def start(self) -> None:
        """The client of the upstream server, in the serving event loop."""
        self.client = httpx.AsyncClient(
            base_url=self.upstream,
            timeout=httpx.Timeout(connect=5.0, read=None, write=10.0, pool=5.0),
            limits=httpx.Limits(max_connections=self.limits.streams, max_keepalive_connections=0),
            trust_env=False,  # never through a proxy of the environment: it is on this machine
        )

    async def close(self) -> None:
        if self.client is not None:
            await self.client.aclose()

    async def __call__(self, scope, receive, send) -> None:  # noqa: ANN001 (ASGI)
        try:
            call = await self._call(scope, receive)
        except RequestError as err:
            await send_json(send, err.status, {"error": str(err)})
            return
        if self.open >= self.limits.streams:
            await send_json(send, 503, {"error": "busy: too many viewers open at once"})
            return
        self.open += 1
        try:
            await self._forward(call, receive, send)
        finally:
            self.open -= 1

    async def _call(self, scope, receive) -> httpx.Request:  # noqa: ANN001
        """The viewer's request as one to the upstream server, checked."""
        if scope["method"] != "POST":
            raise RequestError(HTTPStatus.METHOD_NOT_ALLOWED, "the viewer's call is a POST")
        headers = dict((k, v) for k, v in scope["headers"] if k in UP)
        if headers.get(b"content-type", b"").split(b";")[0].strip() not in GRPC_WEB:
            raise RequestError(
                HTTPStatus.UNSUPPORTED_MEDIA_TYPE, "expected application/grpc-web+proto"
            )
        body = await read_body(scope, receive, self.limits, most=CALL_BYTES)
        return self.client.build_request("POST", READ_MESSAGES, content=body, headers=headers)

    async def _forward(self, call: httpx.Request, receive, send) -> None:  # noqa: ANN001
        try:
            answer = await self.client.send(call, stream=True)
        except httpx.HTTPError as err:
            await send_json(send, 502, {"error": f"the viewer's server did not answer: {err}"})
            return
        try:
            headers = [(k.lower(), v) for k, v in answer.headers.raw if k.lower() in DOWN]
            await send(
                {"type": "http.response.start", "status": answer.status_code, "headers": headers}
            )
            async with anyio.create_task_group() as group:
                group.start_soon(_cancel_on_disconnect, receive, group.cancel_scope)
                async for chunk in answer.aiter_raw():
                    await send({"type": "http.response.body", "body": chunk, "more_body": True})
                await send({"type": "http.response.body", "body": b""})
                group.cancel_scope.cancel()
        except httpx.HTTPError:
            pass  # the upstream stream broke off: the browser's ends with it
        finally:
            with anyio.CancelScope(shield=True):
                await answer.aclose()


async def _cancel_on_disconnect(receive, scope: anyio.CancelScope) -> None:  # noqa: ANN001
    """Wait for the browser to go away, then stop the stream (and so its upstream)."""
    while (await receive())["type"] != "http.disconnect":
        pass
    scope.cancel()
