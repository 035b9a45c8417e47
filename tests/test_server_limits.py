"""The page's server under load and against slow clients: 200 requests at once are each
answered or refused at once with 503, clients that send their request a byte at a time
get a bounded time for it and shut no one else out; and the session's token as given,
from the environment, or (on loopback only) none; over TLS where asked.

Every connection goes to 127.0.0.1, even to a server bound to 0.0.0.0."""

import argparse
import contextlib
import selectors
import socket
import ssl
import subprocess
import threading
import time
import urllib.request
from http.client import HTTPException

import httpx
import pytest
from test_server import GRPC, answers, get

from garnet_viz.cli import main
from garnet_viz.commands.annotate import page_options
from garnet_viz.pipeline.annotation import AnnotationSession
from garnet_viz.web.server import TOKEN_HEADER, AnnotationServer, Limits


@pytest.fixture(scope="module")
def session(trained):
    return AnnotationSession.open(*trained)


@pytest.fixture
def served(session):
    """Start a page's server with the given options; all closed after the test."""
    servers = []

    def start(**options) -> AnnotationServer:
        server = AnnotationServer(session, GRPC, **options)
        server.start()
        servers.append(server)
        return server

    yield start
    for server in servers:
        server.close()


def request_bytes(server: AnnotationServer, path: str = "/api/state") -> bytes:
    port = server.server_address[1]
    return (
        f"GET {path} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n{TOKEN_HEADER}: {server.token}\r\n"
        "Connection: close\r\n\r\n"
    ).encode()


def all_at_once(server: AnnotationServer, count: int, timeout_s: float) -> list[tuple]:
    """``count`` requests sent together from one thread: each one's status (None: no
    answer within ``timeout_s``) and the seconds it took."""
    selector = selectors.DefaultSelector()
    start = time.monotonic()
    for _ in range(count):
        sock = socket.create_connection(("127.0.0.1", server.server_address[1]), 10)
        sock.sendall(request_bytes(server))
        sock.setblocking(False)
        selector.register(sock, selectors.EVENT_READ, [])
    results = []
    while selector.get_map() and time.monotonic() - start < timeout_s:
        for key, _ in selector.select(timeout=1.0):
            chunk = key.fileobj.recv(65536)
            key.data.append(chunk)
            if not chunk:
                head = b"".join(key.data)
                status = int(head.split(b" ")[1]) if head.startswith(b"HTTP/1.1 ") else -1
                results.append((status, time.monotonic() - start))
                selector.unregister(key.fileobj)
                key.fileobj.close()
    for key in list(selector.get_map().values()):
        results.append((None, timeout_s))
        key.fileobj.close()
    return results


def test_two_hundred_requests_at_once_are_each_answered_or_refused_with_503(served):
    server = served()
    results = all_at_once(server, 200, timeout_s=60.0)
    statuses = [s for s, _ in results]
    assert None not in statuses and set(statuses) <= {200, 503}, statuses
    assert statuses.count(200) >= Limits().requests  # as many as it serves at once, at least
    refused = [t for s, t in results if s == 503]
    assert all(t < 10 for t in refused), max(refused, default=0)  # at once, not queued
    assert answers(server)


def test_requests_beyond_the_bound_get_503_at_once_while_the_others_are_served(
    served, session, monkeypatch
):
    server = served(limits=Limits(requests=4))
    entered, release = threading.Semaphore(0), threading.Event()
    state = session.state

    def held_state():
        entered.release()
        release.wait(30)
        return state()

    monkeypatch.setattr(session, "state", held_state)
    held = [socket.create_connection(("127.0.0.1", server.server_address[1]), 10) for _ in range(4)]
    try:
        for sock in held:
            sock.sendall(request_bytes(server))
        assert all(entered.acquire(timeout=30) for _ in held)  # four are being served
        status, body = get(server, "/api/state", {TOKEN_HEADER: server.token})
        assert status == 503 and b"busy" in body
    finally:
        release.set()
        for sock in held:
            assert sock.recv(65536).startswith(b"HTTP/1.1 200")
            sock.close()
    monkeypatch.undo()
    assert answers(server)


def test_clients_that_send_a_byte_at_a_time_get_408_in_bounded_time_and_shut_no_one_out(served):
    server = served(limits=Limits(head_s=2.0))
    port = server.server_address[1]
    slow = [socket.create_connection(("127.0.0.1", port), 10) for _ in range(40)]
    request = request_bytes(server)
    answered, sent, start = {}, 0, time.monotonic()
    try:
        while len(answered) < len(slow) and time.monotonic() - start < 20:
            for i, sock in enumerate(slow):  # one more byte of the head each
                if i not in answered:
                    with contextlib.suppress(OSError):  # one refused meanwhile
                        sock.sendall(request[sent : sent + 1])
            sent += 1
            assert answers(server)  # everyone else is served meanwhile
            readable = selectors.DefaultSelector()
            for i, sock in enumerate(slow):
                if i not in answered:
                    readable.register(sock, selectors.EVENT_READ, i)
            for key, _ in readable.select(timeout=0.5):
                answered[key.data] = (key.fileobj.recv(65536), time.monotonic() - start)
            readable.close()
    finally:
        for sock in slow:
            sock.close()
    assert len(answered) == 40 and sent < len(request)  # none got its head in
    assert all(answer.startswith(b"HTTP/1.1 408") for answer, _ in answered.values())
    assert max(t for _, t in answered.values()) < 2.0 + 5.0  # the deadline, and a margin


def test_a_given_token_is_the_links_and_the_environment_gives_one_too(served, monkeypatch):
    server = served(token="a-token-of-my-own-0123")
    assert server.link.endswith("/?token=a-token-of-my-own-0123")
    assert get(server, "/api/state", {TOKEN_HEADER: "a-token-of-my-own-0123"})[0] == 200
    monkeypatch.setenv("GARNET_VIZ_TOKEN", "from-the-environment-42")
    args = argparse.Namespace(token=None, bind="0.0.0.0", certfile=None, keyfile=None)
    assert page_options(args)["token"] == "from-the-environment-42"
    with pytest.raises(ValueError, match="16 to 256 characters"):
        page_options(argparse.Namespace(**{**vars(args), "token": "short"}))


def test_no_token_is_allowed_on_loopback_only(served, tmp_path, capsys):
    server = served(token="")
    assert server.token is None and server.link == server.url
    assert get(server, "/")[0] == 200 and get(server, "/api/state")[0] == 200
    assert get(server, "/api/state", {"Host": "garnet-box.lan"})[0] == 403  # still this Host
    with pytest.raises(ValueError, match="needs a token"):
        served(token="", bind="0.0.0.0")
    status = main(["annotate", str(tmp_path), "--bind", "0.0.0.0", "--token", ""])
    assert status == 2 and "needs a token" in capsys.readouterr().err


def test_over_tls_the_page_is_https_and_its_cookie_secure(served, tmp_path):
    cert, key = tmp_path / "cert.pem", tmp_path / "key.pem"
    subprocess.run(
        ["openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "1"]
        + ["-subj", "/CN=127.0.0.1", "-addext", "subjectAltName=IP:127.0.0.1"]
        + ["-keyout", str(key), "-out", str(cert)],
        check=True,
        capture_output=True,
    )
    server = served(certfile=cert, keyfile=key)
    assert server.link.startswith("https://127.0.0.1:")
    trusted = ssl.create_default_context(cafile=str(cert))
    answer = httpx.get(server.link, verify=trusted, timeout=30)
    assert answer.status_code == 200 and "; Secure" in answer.headers["set-cookie"]
    with pytest.raises((OSError, HTTPException)):  # plain http gets no page
        urllib.request.urlopen(server.link.replace("https:", "http:"), timeout=10)
