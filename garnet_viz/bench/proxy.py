"""The viewer's stream through the page's own port against straight from Rerun's gRPC
server: the time for a message of 100,000 points to reach a page in headless Chromium,
one way then the other, in one run.

The page reads both gRPC-web streams itself (``fetch``, frame by frame), so that the figure
is the transport's: the viewer's decoding and drawing, the same either way, are left out.
The message's time starts when Python logs it and ends when its last byte is in the page
(both clocks are this machine's wall clock).
"""

from __future__ import annotations

import secrets
import time

import numpy as np

from garnet_viz.bench.measure import figure

POINTS = 100_000
# One stream at a time, read frame by frame into ``window.frames``: each frame's size and
# the wall-clock time its last byte came. Straight is cross-origin (Rerun's server grants
# 127.0.0.1 origins); through the page, same-origin with the token.
READER = """
() => {
  window.open_stream = (url, headers) => {
    window.frames_in = [];
    window.stop_stream = new AbortController();
    const frame = new Uint8Array(5);  // an empty gRPC-web frame: the viewer's request
    (async () => {
      const response = await fetch(url, {
        method: "POST", body: frame, signal: window.stop_stream.signal,
        headers: {"Content-Type": "application/grpc-web+proto", "X-Grpc-Web": "1", ...headers},
      });
      const reader = response.body.getReader();
      let buffer = new Uint8Array(0);
      for (;;) {
        const {value, done} = await reader.read();
        if (done) return;
        const joined = new Uint8Array(buffer.length + value.length);
        joined.set(buffer); joined.set(value, buffer.length); buffer = joined;
        while (buffer.length >= 5) {
          const size = new DataView(buffer.buffer, buffer.byteOffset + 1, 4).getUint32(0);
          if (buffer.length < 5 + size) break;
          window.frames_in.push([size, performance.timeOrigin + performance.now()]);
          buffer = buffer.slice(5 + size);
        }
      }
    })().catch(() => {});
  };
}
"""
# Resolves once the stream holds ``count`` frames and (with ``smallest``) a frame of at
# least that many bytes at or past index ``count``: its [index, wall-clock ms]; so Python
# waits without asking again and again.
WAIT = """
([count, smallest, timeout_ms]) => new Promise((resolve) => {
  const start = performance.now();
  const look = () => {
    const frames = window.frames_in;
    let found = null;
    for (let i = count; smallest && i < frames.length && !found; i++)
      if (frames[i][0] >= smallest) found = [i, frames[i][1]];
    const ready = frames.length >= count && (!smallest || found);
    if (ready || performance.now() - start > timeout_ms) resolve(ready ? (found || true) : null);
    else setTimeout(look, 1);
  };
  look();
})
"""


def bench_workbench_proxy(repeats: int = 15, timeout_s: float = 60.0) -> dict | None:
    """Messages of ``POINTS`` points logged one at a time, each read by the page either
    straight from Rerun's server or through the page's server, in turn, one stream open
    at a time (each new one first catches up with what Rerun's server holds): the ratio of
    the medians of their times, with both. None without Chromium or Playwright."""
    import rerun as rr

    from garnet_viz.viz.browser import chromium_path, launch
    from garnet_viz.viz.sinks import free_port, grpc_url, start_grpc_server, stop_server
    from garnet_viz.web.guard import TOKEN_HEADER
    from garnet_viz.web.proxy import READ_MESSAGES
    from garnet_viz.web.viewer_front import front

    if chromium_path() is None:
        return None
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        return None
    grpc_port = free_port()
    viewer_server = start_grpc_server("127.0.0.1", grpc_port)
    token = secrets.token_urlsafe(24)
    page_server = front("127.0.0.1", 0, grpc_port, token)  # the page's port, with its proxy
    page_server.start()
    origin = f"http://127.0.0.1:{page_server.socket.getsockname()[1]}"
    rec = rr.RecordingStream("proxy_bench")
    rec.connect_grpc(grpc_url("127.0.0.1", grpc_port))
    paths = {
        "direct": (f"http://127.0.0.1:{grpc_port}{READ_MESSAGES}", {}),
        "proxied": (READ_MESSAGES, {TOKEN_HEADER: token}),
    }
    try:
        with sync_playwright() as playwright:
            browser = launch(playwright)
            page = browser.new_page()
            page.goto(f"{origin}/nothing")  # a document of the page's origin
            page.evaluate(READER)
            times = _message_times(page, rec, paths, repeats, timeout_s)
            browser.close()
    finally:
        rec.disconnect()
        page_server.close()
        stop_server(viewer_server)
    direct, proxied = (float(np.median(times[k])) for k in ("direct", "proxied"))
    return figure(
        "workbench_proxy_ratio",
        "ratio",
        [proxied / direct],
        points=POINTS,
        messages_each_way=repeats,
        direct_median_ms=1000 * direct,
        proxied_median_ms=1000 * proxied,
        direct_ms=[round(1000 * t, 2) for t in times["direct"]],
        proxied_ms=[round(1000 * t, 2) for t in times["proxied"]],
        target=1.2,
    )


def _message_times(page, rec, paths: dict, repeats: int, timeout_s: float) -> dict:  # noqa: ANN001
    """Each way's seconds for a message to come, ``repeats`` messages each, in turn."""
    import rerun as rr

    rng = np.random.default_rng(0)
    times: dict[str, list[float]] = {"direct": [], "proxied": []}
    held = 0  # frames Rerun's server holds: a new stream replays them first
    for i in range(2 * repeats + 2):  # the first two warm both paths up
        path = "direct" if i % 2 == 0 else "proxied"
        page.evaluate("([url, headers]) => window.open_stream(url, headers)", paths[path])
        _wait(page, [held, 0, 1000 * timeout_s])
        start = time.time()
        rec.log(f"points/{i}", rr.Points2D(rng.normal(size=(POINTS, 2)).astype("f4")))
        rec.flush()
        index, at_ms = _wait(page, [held, POINTS * 4, 1000 * timeout_s])
        held = index + 1
        page.evaluate("window.stop_stream.abort()")
        if i >= 2:
            times[path].append(at_ms / 1000 - start)
    return times


def _wait(page, question: list):  # noqa: ANN001, ANN202
    answer = page.evaluate(WAIT, question)
    if answer is None:
        raise RuntimeError(f"the stream did not bring {question[:2]} (frames, bytes) in time")
    return answer
