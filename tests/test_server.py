"""The page's HTTP server: requests it cannot read get a 4xx answer with a reason and the
server goes on; the token comes only with the printed link, and becomes the session's
cookie; the origin of either local name is accepted; requests served at once are bounded.

Every connection goes to 127.0.0.1, even to a server bound to 0.0.0.0."""

import json
import socket
import threading
import urllib.error
import urllib.request
from pathlib import Path

import pytest
from authors_files import write_published_map
from page_config import page_config, page_scripts
from trained_fixture import copy_trained, workbench_of

from garnet_viz.cli import main
from garnet_viz.pipeline.annotation import AnnotationSession
from garnet_viz.pipeline.database import label_store
from garnet_viz.pipeline.map_session import MapSession
from garnet_viz.pipeline.page_state import page_schema
from garnet_viz.web.server import (
    PAGE,
    TOKEN_HEADER,
    AnnotationServer,
    Limits,
    page_with_config,
    session_servers,
)

GRPC = "rerun+http://127.0.0.1:1/proxy"
MODULE = {"type": "module", "src": "/page.js"}  # the page's script, a module of its own


@pytest.fixture(scope="module")
def copied(trained, tmp_path_factory):
    """A private copy of the trained database (its label store may change)."""
    return copy_trained(trained, tmp_path_factory.mktemp("server"))


@pytest.fixture(scope="module")
def session(copied):
    return AnnotationSession.open(*copied)


@pytest.fixture(scope="module")
def page(session, copied):
    """The workbench's server on loopback."""
    server = AnnotationServer(session, GRPC, workbench=workbench_of(session, copied[1]))
    server.start()
    yield server
    server.close()


@pytest.fixture
def open_page(session):
    """The Annotate tab's server bound to every address (connected to on 127.0.0.1 only)."""
    server = AnnotationServer(session, GRPC, bind="0.0.0.0")
    server.start()
    yield server
    server.close()


def raw(server: AnnotationServer, data: bytes, timeout: float = 10.0) -> tuple[int, bytes]:
    """Send a request's bytes as written to 127.0.0.1; the answer's status and body."""
    with socket.create_connection(("127.0.0.1", server.server_address[1]), timeout) as sock:
        sock.sendall(data)
        chunks = []
        while chunk := sock.recv(65536):
            chunks.append(chunk)
    head, _, body = b"".join(chunks).partition(b"\r\n\r\n")
    return int(head.split(b" ")[1]), body


def host(server: AnnotationServer, name: str = "127.0.0.1") -> str:
    return f"{name}:{server.server_address[1]}"


def post(server, action: str, body: bytes, headers: dict[str, bytes] | None = None) -> bytes:
    """A POST request's bytes: the token, this Host, ``body`` with its length."""
    lines = {b"Host": host(server).encode(), TOKEN_HEADER.encode(): server.token.encode()}
    lines.update({k.encode(): v for k, v in (headers or {}).items()})
    lines[b"Content-Length"] = str(len(body)).encode()
    head = b"".join(k + b": " + v + b"\r\n" for k, v in lines.items())
    return b"POST /api/" + action.encode() + b" HTTP/1.1\r\n" + head + b"\r\n" + body


def get(server, path: str, headers: dict[str, str] | None = None) -> tuple[int, bytes]:
    """A GET through urllib, to 127.0.0.1 whatever the server is bound to."""
    url = f"http://127.0.0.1:{server.server_address[1]}{path}"
    request = urllib.request.Request(url, headers=headers or {})
    try:
        with urllib.request.urlopen(request, timeout=30) as response:
            return response.status, response.read()
    except urllib.error.HTTPError as err:
        return err.code, err.read()


def answers(server) -> bool:
    """Whether the server answers the page's first call."""
    return get(server, "/api/state", {TOKEN_HEADER: server.token})[0] == 200


def test_a_token_that_is_not_ascii_is_refused_with_403_and_the_server_goes_on(page):
    for token in ("tök".encode(), b"\xff\xfe", "é".encode() * 32):
        request = post(page, "state", b"{}", {TOKEN_HEADER: token})
        status, body = raw(page, request)
        assert status == 403 and b"wrong session token" in body
        for line in (TOKEN_HEADER.encode() + b": ", cookie_name(page).encode() + b"="):
            line = line if line.startswith(b"X-") else b"Cookie: " + line
            head = b"Host: " + host(page).encode() + b"\r\n" + line + token + b"\r\n"
            assert raw(page, _get(b"/rrd/folds.rrd", head))[0] in (400, 403)
    assert answers(page)


def _get(path: bytes, lines: bytes = b"Host: HOST\r\nX-Garnet-Token: TOKEN\r\n") -> bytes:
    return b"GET " + path + b" HTTP/1.1\r\n" + lines + b"\r\n"


def cookie_name(server: AnnotationServer) -> str:
    return f"garnet_viz_{server.server_address[1]}"


# h11 (uvicorn's parser) refuses a request line or headers it cannot read before the
# application sees them, with its own reason
UNREADABLE_HTTP = b"Invalid HTTP request"
UNREADABLE = {  # a request the server cannot read -> its status, a piece of its reason
    "a path that is not ASCII": (_get(b"/api/st\xe4te"), 400, UNREADABLE_HTTP),
    "a path whose escapes are not UTF-8": (_get(b"/api/%ff%fe"), 400, b"does not decode"),
    "a query whose escapes are not UTF-8": (_get(b"/?sequence=%ff"), 400, b"does not decode"),
    "a Host that is not UTF-8": (_get(b"/", b"Host: \xff\xfe\r\n"), 403, b"unexpected Host"),
    "no Host": (_get(b"/api/state", b"X-Garnet-Token: TOKEN\r\n"), 400, UNREADABLE_HTTP),
    "two Hosts": (_get(b"/", b"Host: HOST\r\nHost: HOST\r\n"), 400, UNREADABLE_HTTP),
    "two tokens": (
        _get(b"/api/state", b"Host: HOST\r\nX-Garnet-Token: TOKEN\r\nX-Garnet-Token: TOKEN\r\n"),
        400,
        b"more than one x-garnet-token",
    ),
    "an rrd name that does not decode": (_get(b"/rrd/%c3.rrd"), 400, b"does not decode"),
    "an rrd name of no test video": (_get(b"/rrd/nosuch_9.rrd"), 404, b"no sequence"),
    "an rrd name that is a path": (_get(b"/rrd/..%2F..%2Fx.rrd"), 404, b"no sequence"),
    "a frame number of 5,000 digits": (
        _get(b"/frame/depth/jeans_1_1/" + b"9" * 5000 + b".png"),
        404,
        b"no depth frame",
    ),
}


@pytest.mark.parametrize("case", UNREADABLE)
def test_a_request_that_cannot_be_read_gets_a_4xx_with_its_reason(page, case):
    request, expected, reason = UNREADABLE[case]
    request = request.replace(b"HOST", host(page).encode()).replace(b"TOKEN", page.token.encode())
    status, body = raw(page, request)
    assert status == expected and reason in body
    assert answers(page)


BAD_BODIES = {  # action, body -> a piece of the reason
    "not UTF-8": ("state", b'{"a": "\xff\xfe"}', b"not JSON"),
    "not JSON": ("state", b"{garment: 1}", b"not JSON"),
    "nested too deep": ("state", b"[" * 100_000, b"not JSON"),
    "not an object": ("undo", b"[1, 2]", b"must be a JSON object"),
    "a version that is a list": ("revert", b'{"version": [1]}', b"version [1]"),
    "a version past any number": ("revert", b'{"version": 1e400}', b"expected a whole number"),
    "a version that is not whole": ("revert", b'{"version": 1.5}', b"expected a whole number"),
    "a version of 400 digits": ("revert", b'{"version": 1' + b"0" * 400 + b"}", b"version 1000"),
    "a base of 400 digits": ("undo", b'{"base": -1' + b"0" * 400 + b"}", b"base -1000"),
    "a frame of 400 digits": ("event", b'{"event": {}, "frame": 1' + b"0" * 400 + b"}", b"frame 1"),
    "a threshold of 400 digits": (
        "thresholds",
        b'{"thresholds": [1' + b"0" * 400 + b", 300]}",
        b"every threshold must be a number",
    ),
    "a version of 5,000 digits": ("revert", b'{"version": 1' + b"0" * 5000 + b"}", b"not JSON"),
    "a version that is true": ("revert", b'{"version": true}', b"expected a whole number"),
    "a base that is text": ("undo", b'{"base": "2"}', b"base '2'"),
    "a base that is infinite": ("undo", b'{"base": Infinity}', b"expected a whole number"),
    "a garment that is a number": ("set_bin", b'{"garment": 5, "bin": "heavy"}', b"garment 5"),
    "a bin that is a list": ("set_bin", b'{"garment": "towels_1", "bin": []}', b"bin []"),
    "a garment that is a list": ("select", b'{"garment": ["towels_1"]}', b"garment ["),
    "a threshold that is NaN": ("thresholds", b'{"thresholds": [NaN, 300]}', b"must be a number"),
    "a threshold that is true": ("thresholds", b'{"thresholds": [true, 300]}', b"be a number"),
    "thresholds that are a number": ("thresholds", b'{"thresholds": 150}', b"expected a list"),
    "a show that is text": ("test_decisions", b'{"show": "yes"}', b"expected true or false"),
    "an event that is a list": ("event", b'{"event": "[]"}', b"expected a viewer event"),
    "an event that is not JSON": ("event", b'{"event": "{"}', b"not JSON"),
    "an event whose items are text": (
        "event",
        b'{"event": {"type": "selection_change", "items": "abc"}}',
        b"items a list",
    ),
    "an event item that is a number": (
        "event",
        b'{"event": {"type": "selection_change", "items": [5]}}',
        b"item 5",
    ),
    "an event instance that is text": (
        "event",
        b'{"event": {"type": "selection_change", "items": [{"instance_id": "1"}]}}',
        b"whole-number instance",
    ),
}


@pytest.mark.parametrize("case", BAD_BODIES)
def test_a_body_of_the_wrong_shape_gets_400_with_its_reason_and_writes_nothing(page, case):
    action, body, reason = BAD_BODIES[case]
    before = label_store(page.session.root).numbers()
    status, answer = raw(page, post(page, action, body))
    assert status == 400 and reason in answer, answer
    assert label_store(page.session.root).numbers() == before
    assert answers(page)


def test_a_chunked_body_is_refused_with_411(page):
    request = post(page, "undo", b"").replace(
        b"Content-Length: 0\r\n", b"Transfer-Encoding: chunked\r\n"
    )
    status, body = raw(page, request + b"2\r\n{}\r\n0\r\n\r\n")
    assert status == 411 and b"Content-Length" in body
    assert answers(page)


def test_a_fault_of_the_server_answers_500_and_the_server_goes_on(page, monkeypatch, capsys):
    def broken():
        raise RuntimeError("a fault")

    monkeypatch.setattr(page.session, "state", broken)
    status, body = get(page, "/api/state", {TOKEN_HEADER: page.token})
    assert status == 500 and b"internal error" in body
    assert "RuntimeError: a fault" in capsys.readouterr().err  # the fault keeps its traceback
    monkeypatch.undo()
    assert answers(page)


def test_a_key_error_of_a_bug_answers_500_not_404_and_keeps_its_traceback(
    page, monkeypatch, capsys
):
    def broken(sequence):
        raise KeyError("a bug's missing key")

    monkeypatch.setattr(page.workbench, "sequence_rrd", broken)
    status, body = get(page, f"/rrd/{page.recordings}/any_video_01.rrd")
    assert status == 500 and b"internal error" in body
    assert "KeyError" in capsys.readouterr().err
    monkeypatch.undo()
    assert get(page, f"/rrd/{page.recordings}/nosuch_video_01.rrd")[0] == 404  # a name of none


def test_a_fold_that_is_not_a_number_gets_400_on_the_maps_page(tmp_path):
    files = [write_published_map(tmp_path / f"embeddings_no_0{k}.csv", k) for k in (1, 2)]
    assert main(["import-map", *map(str, files), "--out", str(tmp_path / "maps")]) == 0
    server = AnnotationServer(MapSession(tmp_path / "maps"), GRPC)
    server.start()
    try:
        for fold in (b'"two"', b"[2]", b"2.5", b"NaN"):
            body = b'{"sequence": "x", "fold": ' + fold + b"}"
            status, answer = raw(server, post(server, "select_video", body))
            assert status == 400 and b"fold" in answer and b"whole number" in answer
        assert answers(server)
    finally:
        server.close()


def test_the_page_needs_its_links_token_which_becomes_a_cookie_it_does_not_hold(open_page):
    token = open_page.token
    assert open_page.link == f"http://127.0.0.1:{open_page.server_address[1]}/?token={token}"
    status, body = get(open_page, "/")
    assert status == 403 and token.encode() not in body
    assert get(open_page, "/?token=guess")[0] == 403
    url = f"http://127.0.0.1:{open_page.server_address[1]}/?token={token}"
    with urllib.request.urlopen(url, timeout=30) as response:
        html, cookie = response.read(), response.headers["Set-Cookie"]
    assert token.encode() not in html  # the page's script never holds it
    assert cookie == f"{cookie_name(open_page)}={token}; Path=/; HttpOnly; SameSite=Strict"
    assert response.headers["Referrer-Policy"] == "no-referrer"
    status, _ = get(open_page, f"/?sequence=x&token={token}")  # a link to one video
    assert status == 200


def test_the_sessions_cookie_serves_the_page_and_its_reads_and_a_change_with_its_origin(page):
    store = label_store(page.session.root)
    before = store.numbers()
    cookie = {"Cookie": f"{cookie_name(page)}={page.token}"}
    assert get(page, "/", cookie)[0] == 200
    assert get(page, "/api/state", cookie)[0] == 200
    assert get(page, "/widget.js", {})[0] == 403  # nothing is served without the session
    edit = b'{"garment": "towels_1", "bin": "heavy"}'
    as_cookie = {TOKEN_HEADER: b"", "Cookie": cookie["Cookie"].encode()}
    status, body = raw(page, post(page, "set_bin", edit, as_cookie))
    assert status == 403 and b"names no Origin" in body  # not this page's script
    other = {**as_cookie, "Origin": f"http://{host(page, 'localhost')}".encode()}
    status, body = raw(page, post(page, "set_bin", edit, other))  # another page's
    assert status == 403 and b"cross-origin" in body
    another_port = {"Cookie": f"garnet_viz_1={page.token}".encode(), TOKEN_HEADER: b""}
    assert raw(page, post(page, "state", b"{}", another_port))[0] == 403
    assert store.numbers() == before
    own = {**as_cookie, "Origin": f"http://{host(page)}".encode()}
    assert raw(page, post(page, "state", b"{}", own))[0] == 200


def test_bound_beyond_loopback_the_api_without_the_token_gets_403(open_page):
    assert get(open_page, "/api/state")[0] == 403
    assert get(open_page, f"/api/state?token={open_page.token}")[0] == 403  # the header's
    status, body = raw(open_page, post(open_page, "undo", b"{}", {TOKEN_HEADER: b""}))
    assert status == 403 and b"wrong session token" in body
    assert answers(open_page)


def test_bound_beyond_loopback_any_name_of_the_machine_serves_with_its_own_origin(open_page):
    name = host(open_page, "garnet-box.lan")  # as a browser on the network names it
    headers = {"Host": name, "Origin": f"http://{name}", TOKEN_HEADER: open_page.token}
    assert get(open_page, "/api/state", headers)[0] == 200
    headers["Origin"] = f"http://{host(open_page)}"  # another origin than its Host's
    assert get(open_page, "/api/state", headers)[0] == 403


def test_on_loopback_too_the_page_needs_the_token_and_other_hosts_are_refused(page):
    status, html = get(page, "/")
    assert status == 403 and page.token.encode() not in html
    assert page.link == f"{page.url}?token={page.token}"
    headers = {"Host": host(page, "garnet-box.lan"), TOKEN_HEADER: page.token}
    status, body = get(page, "/api/state", headers)
    assert status == 403 and b"unexpected Host" in body


def test_the_pages_settings_are_data_with_its_mode_viewer_address_and_recordings_key(page):
    for name in ("127.0.0.1", "localhost"):  # the viewer asks the name the browser used
        headers = {"Host": host(page, name), TOKEN_HEADER: page.token}
        status, html = get(page, "/", headers)
        assert status == 200 and page_config(html) == {
            "mode": "workbench",
            "viewer": f"rerun+http://{host(page, name)}/proxy",
            "recordings": page.recordings,
            "schema": page_schema(),  # the answers' fields, which the page's reader checks
        }
    scripts = [attrs for attrs, _ in page_scripts(html)]
    assert scripts == [{"type": "application/json", "id": "config"}, MODULE]
    assert get(page, "/page.js")[0] == 403  # the page's script needs the session too
    status, script = get(page, "/page.js", {TOKEN_HEADER: page.token})
    assert status == 200 and b'JSON.parse(document.getElementById("config")' in script
    assert page.token.encode() not in script
    assert b'import "/page_start.js"' in script  # what both pages run first, served too:
    assert get(page, "/page_start.js")[0] == 403
    status, start = get(page, "/page_start.js", {TOKEN_HEADER: page.token})
    assert status == 200 and b"crypto.randomUUID =" in start


def test_a_setting_that_holds_a_script_end_stays_inside_the_settings_element():
    config = {"mode": "annotate", "viewer": "</script><script>alert(1)</script><!--&amp;"}
    html = page_with_config(PAGE.read_text(), config)
    assert page_config(html) == config  # read back as written, by an HTML parser
    scripts = [attrs for attrs, _ in page_scripts(html)]
    assert scripts == [{"type": "application/json", "id": "config"}, MODULE]
    assert b"</script><script>" not in html and b"<!--&amp;" not in html
    with pytest.raises(ValueError, match="2 places for its settings"):
        page_with_config(PAGE.read_text() * 2, config)


def test_the_page_opened_as_localhost_may_edit(page):
    store = label_store(page.session.root)
    before = store.numbers()
    local = host(page, "localhost")
    headers = {
        "Host": local,
        "Origin": f"http://{local}",
        TOKEN_HEADER: page.token,
        "Content-Type": "application/json",
    }
    edit = {"garment": "towels_1", "bin": "heavy", "base": before[-1]}
    url = f"http://127.0.0.1:{page.server_address[1]}/api/set_bin"
    request = urllib.request.Request(url, json.dumps(edit).encode(), headers)
    with urllib.request.urlopen(request, timeout=60) as response:
        assert response.status == 200
    assert store.numbers() == [*before, before[-1] + 1]
    # the origin of the other local name than the request's Host is another page's
    other = {"Host": local.encode(), "Origin": f"http://{host(page)}".encode()}
    status, body = raw(page, post(page, "undo", b"{}", other))
    assert status == 403 and b"cross-origin" in body
    assert store.numbers() == [*before, before[-1] + 1]


def test_connections_that_send_nothing_hold_no_thread_and_shut_no_one_out(session):
    limits = Limits(per_client=8, head_s=30.0)
    server = AnnotationServer(session, GRPC, limits=limits)
    server.start()
    before = threading.active_count()
    port = server.server_address[1]
    idle = []
    try:
        idle = [socket.create_connection(("127.0.0.1", port), 5) for _ in range(20)]
        assert answers(server)  # the client's oldest idle connections made room
        assert threading.active_count() - before <= 2  # the worker threads of the calls
        closed = 0
        for sock in idle[:12]:  # past its share of 8: the oldest are answered 503, closed
            sock.settimeout(10)
            closed += sock.recv(65536).startswith(b"HTTP/1.1 503")
        assert closed == 12
    finally:
        for sock in idle:
            sock.close()
        server.close()


def test_a_full_server_closes_its_oldest_idle_connection_for_a_new_one(session):
    server = AnnotationServer(session, GRPC, limits=Limits(connections=6, head_s=30.0))
    server.start()
    idle = []
    try:
        port = server.server_address[1]
        idle = [socket.create_connection(("127.0.0.1", port), 5) for _ in range(6)]
        assert answers(server)  # a seventh: the oldest idle one made room
        idle[0].settimeout(10)
        assert idle[0].recv(65536).startswith(b"HTTP/1.1 503")
    finally:
        for sock in idle:
            sock.close()
        server.close()


@pytest.mark.slow
def test_in_a_browser_the_printed_link_and_the_localhost_address_both_edit(trained_copy):
    pytest.importorskip("playwright")
    from playwright.sync_api import sync_playwright

    from garnet_viz.viz.browser import chromium_path, launch, local_page

    if chromium_path() is None:
        pytest.skip("Debian's chromium is not installed")
    session = AnnotationSession.open(*trained_copy)
    open_server = AnnotationServer(session, GRPC, bind="0.0.0.0")
    local_server = AnnotationServer(session, GRPC)
    for server in (open_server, local_server):
        server.start()
    try:
        with sync_playwright() as playwright:
            browser = launch(playwright)
            page = local_page(browser, (1200, 800))
            for address, garment, moved, version in (
                (open_server.link, "towels_1", "heavy", 2),  # the token read from its address
                (local_server.link.replace("127.0.0.1", "localhost"), "jeans_2", "light", 3),
            ):
                page.goto(address)
                page.wait_for_selector(f"body[data-version='{version - 1}']", timeout=60_000)
                page.click(f"#garment-{garment}")  # the session may hold another selected
                page.wait_for_selector(f"#selected-garment:text-is('{garment}')", timeout=30_000)
                page.select_option("#bin-select", moved)
                page.click("#move-bin")
                page.wait_for_selector(f"body[data-version='{version}']", timeout=120_000)
            browser.close()
    finally:
        for server in (open_server, local_server):
            server.close()
    weight = label_store(session.root).current().labels.weight
    assert (weight["towels_1"], weight["jeans_2"]) == ("heavy", "light")


def test_rerun_s_server_listens_on_loopback_only_whatever_the_page_binds(session):
    with session_servers(session, bind="0.0.0.0") as page:
        grpc_port = int(page.upstream.rsplit(":", 1)[1])
        assert listening(page.server_address[1]) == ["00000000"]  # the page: every address
        assert listening(grpc_port) == ["0100007F"]  # Rerun's: 127.0.0.1 alone


def listening(port: int) -> list[str]:
    """The addresses (hex, as /proc/net/tcp and tcp6 write them) listening on ``port``."""
    found = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for row in Path(table).read_text().splitlines()[1:]:
            local, state = row.split()[1], row.split()[3]
            if state == "0A" and local.endswith(f":{port:04X}"):
                found.append(local.rsplit(":", 1)[0])
    return found


def test_forwarded_headers_and_upgrades_change_nothing(page):
    own = f"http://{host(page)}"
    forwarded = {TOKEN_HEADER: page.token, "X-Forwarded-Proto": "https", "Origin": own}
    assert get(page, "/api/state", forwarded)[0] == 200  # still this http page's origin
    upgrade = {"Connection": "Upgrade", "Upgrade": "websocket", "Sec-WebSocket-Version": "13"}
    status, body = get(page, "/api/state", {**upgrade, "Sec-WebSocket-Key": "x" * 24})
    assert status == 403 and b"session token" in body  # an ordinary request, checked
    assert answers(page)
