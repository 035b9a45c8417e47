"""The viewer's gRPC-web stream through the page's own port: the same bytes as Rerun's
server sends directly, only with the session and from this page's origin, the one call
the viewer makes, a bounded number at once, and a client that goes away closes the stream
to Rerun's server.

Every connection goes to 127.0.0.1, even to a server bound to 0.0.0.0."""

import socket
import struct
import time
import types
from pathlib import Path

import httpx
import numpy as np
import pytest

from garnet_viz.viz.sinks import free_port, grpc_url, start_grpc_server
from garnet_viz.web.proxy import READ_MESSAGES
from garnet_viz.web.server import TOKEN_HEADER, AnnotationServer, Limits

EMPTY_FRAME = b"\x00\x00\x00\x00\x00"  # what the viewer sends: an empty gRPC-web frame
GRPC_WEB = {"Content-Type": "application/grpc-web+proto", "X-Grpc-Web": "1"}


@pytest.fixture(scope="module")
def rerun_server():
    """Rerun's gRPC server on 127.0.0.1 holding one small recording."""
    import rerun as rr

    port = free_port()
    process = start_grpc_server("127.0.0.1", port)
    rec = rr.RecordingStream("proxy_test", recording_id="proxy_test")
    rec.connect_grpc(grpc_url("127.0.0.1", port))
    rec.log("points", rr.Points2D(np.arange(2000, dtype=np.float32).reshape(-1, 2)))
    rec.flush()
    yield port
    rec.disconnect()
    process.terminate()
    process.wait(10)


def serve(port: int, **options) -> AnnotationServer:
    """A page's server on every address (a stand-in session: only the stream is asked)."""
    server = AnnotationServer(
        types.SimpleNamespace(), grpc_url("127.0.0.1", port), bind="0.0.0.0", **options
    )
    server.start()
    return server


@pytest.fixture
def page(rerun_server):
    server = serve(rerun_server)
    yield server
    server.close()


def address(server: AnnotationServer) -> str:
    return f"http://127.0.0.1:{server.server_address[1]}"


def read_frames(response: httpx.Response, *, count: int = 0, size: int = 0) -> list[bytes]:
    """Whole gRPC-web frames from the start of a stream: ``count`` of them, or as many as
    hold ``size`` bytes."""
    data, frames, chunks = b"", [], response.iter_raw()
    while len(frames) < count or sum(map(len, frames)) < size:
        while len(data) < 5 or len(data) < 5 + struct.unpack(">I", data[1:5])[0]:
            data += next(chunks)
        end = 5 + struct.unpack(">I", data[1:5])[0]
        frames.append(data[:end])
        data = data[end:]
    return frames


def test_the_proxied_stream_is_the_stream_of_rerun_s_server_byte_for_byte(page, rerun_server):
    direct = httpx.Client(base_url=f"http://127.0.0.1:{rerun_server}", timeout=30)
    proxied = httpx.Client(base_url=address(page), timeout=30)
    headers = {**GRPC_WEB, TOKEN_HEADER: page.token}
    with (
        direct.stream("POST", READ_MESSAGES, content=EMPTY_FRAME, headers=GRPC_WEB) as one,
        proxied.stream("POST", READ_MESSAGES, content=EMPTY_FRAME, headers=headers) as other,
    ):
        assert one.status_code == other.status_code == 200
        assert other.headers["content-type"] == "application/grpc-web+proto"
        first = read_frames(one, size=8_000)  # the points (8 kB) came
        assert read_frames(other, count=len(first)) == first


def test_the_stream_needs_the_session_and_this_page_s_origin(page):
    client = httpx.Client(base_url=address(page), timeout=30)
    own = f"http://127.0.0.1:{page.server_address[1]}"
    cookie = {"Cookie": f"garnet_viz_{page.server_address[1]}={page.token}"}
    for headers in (
        {},  # no cookie, no token
        {"Cookie": f"garnet_viz_{page.server_address[1]}=guess"},
        {**cookie, "Origin": "http://192.168.1.5:9092"},  # another origin's page
        {**cookie, "Origin": own.replace("127.0.0.1", "localhost")},
        {TOKEN_HEADER: page.token, "Origin": "http://evil.example"},
    ):
        answer = client.post(READ_MESSAGES, content=EMPTY_FRAME, headers={**GRPC_WEB, **headers})
        assert answer.status_code == 403, headers
    with client.stream(
        "POST", READ_MESSAGES, content=EMPTY_FRAME, headers={**GRPC_WEB, **cookie, "Origin": own}
    ) as answer:
        assert answer.status_code == 200  # the page's own, with its cookie


def test_only_the_viewer_s_call_is_forwarded(page):
    client = httpx.Client(base_url=address(page), timeout=30)
    token = {TOKEN_HEADER: page.token}
    assert client.get(READ_MESSAGES, headers=token).status_code == 405
    write = "/rerun.sdk_comms.v1alpha1.MessageProxyService/WriteMessages"
    assert client.post(write, content=EMPTY_FRAME, headers={**GRPC_WEB, **token}).status_code == 404
    plain = {"Content-Type": "application/json", **token}
    assert client.post(READ_MESSAGES, content=b"{}", headers=plain).status_code == 415
    big = client.post(READ_MESSAGES, content=b"\0" * 100_000, headers={**GRPC_WEB, **token})
    assert big.status_code == 413


def upstream_connections(port: int) -> int:
    """Open TCP connections from this machine to 127.0.0.1:``port`` (/proc/net/tcp)."""
    target = f"0100007F:{port:04X}"
    rows = Path("/proc/net/tcp").read_text().splitlines()[1:]
    return sum(1 for r in rows if r.split()[2] == target and r.split()[3] == "01")


def wait_for(condition, timeout_s: float = 15.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.05)
    return condition()


def test_a_client_that_goes_away_closes_the_stream_to_rerun_s_server(page, rerun_server):
    before = upstream_connections(rerun_server)
    with socket.create_connection(("127.0.0.1", page.server_address[1]), 10) as sock:
        head = (
            f"POST {READ_MESSAGES} HTTP/1.1\r\nHost: 127.0.0.1:{page.server_address[1]}\r\n"
            f"{TOKEN_HEADER}: {page.token}\r\nContent-Type: application/grpc-web+proto\r\n"
            "Content-Length: 5\r\n\r\n"
        )
        sock.sendall(head.encode() + EMPTY_FRAME)
        assert sock.recv(65536).startswith(b"HTTP/1.1 200")
        assert upstream_connections(rerun_server) == before + 1
    assert wait_for(lambda: upstream_connections(rerun_server) == before)


def test_streams_beyond_the_bound_get_503_at_once(rerun_server):
    server = serve(rerun_server, limits=Limits(streams=1))
    try:
        client = httpx.Client(base_url=address(server), timeout=30)
        headers = {**GRPC_WEB, TOKEN_HEADER: server.token}
        with client.stream("POST", READ_MESSAGES, content=EMPTY_FRAME, headers=headers) as one:
            assert one.status_code == 200
            started = time.monotonic()
            other = client.post(READ_MESSAGES, content=EMPTY_FRAME, headers=headers)
            assert other.status_code == 503 and time.monotonic() - started < 5
    finally:
        server.close()
