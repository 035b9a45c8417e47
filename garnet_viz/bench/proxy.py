"""The viewer's stream through the page's own port against straight from Rerun's gRPC
server: the time for a message of 100,000 points to reach a page in headless Chromium
both ways at once, the same messages, in one run.

The page reads both gRPC-web streams itself (``fetch``, frame by frame), so that the figure
is the transport's: the viewer's decoding and drawing, the same either way, are left out.
The message's time starts when Python logs it and ends when its last byte is in the page
(both clocks are this machine's wall clock).
"""

from __future__ import annotations

import time
import types

import numpy as np

from garnet_viz.bench.measure import figure

POINTS = 100_000
# Both streams, read frame by frame: each frame's size and the wall-clock time its last
# byte came. The direct one is cross-origin (Rerun's server grants 127.0.0.1 origins).
READER = """
([direct, proxied, token]) => {
  const frame = new Uint8Array(5);  // an empty gRPC-web frame: the viewer's request
  window.arrived = {direct: [], proxied: []};
  const read = async (name, url, headers) => {
    const response = await fetch(url, {method: "POST", body: frame, headers: {
      "Content-Type": "application/grpc-web+proto", "X-Grpc-Web": "1", ...headers}});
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
        window.arrived[name].push([size, performance.timeOrigin + performance.now()]);
        buffer = buffer.slice(5 + size);
      }
    }
  };
  read("direct", direct, {});
  read("proxied", proxied, {"X-Garnet-Token": token});
}
"""


def _arrival(page, stream: str, after: int, smallest: int) -> tuple[int, float] | None:
    """The first frame of ``stream`` past index ``after`` of at least ``smallest`` bytes:
    its index and the wall-clock second it came, or None yet."""
    frames = page.evaluate(f"window.arrived.{stream}")
    for i, (size, at_ms) in enumerate(frames[after:], start=after):
        if size >= smallest:
            return i, at_ms / 1000
    return None


def bench_workbench_proxy(repeats: int = 15, timeout_s: float = 60.0) -> dict | None:
    """Messages of ``POINTS`` points logged one at a time, each read by the page straight
    from Rerun's server and through the page's server: the ratio of their times, each
    message's (median), with both medians. None without Chromium or Playwright."""
    import rerun as rr

    from garnet_viz.viz.browser import chromium_path, launch
    from garnet_viz.viz.sinks import free_port, grpc_url, start_grpc_server
    from garnet_viz.web.proxy import READ_MESSAGES
    from garnet_viz.web.server import AnnotationServer

    if chromium_path() is None:
        return None
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        return None
    grpc_port = free_port()
    viewer_server = start_grpc_server("127.0.0.1", grpc_port)
    page_server = AnnotationServer(types.SimpleNamespace(), grpc_url("127.0.0.1", grpc_port))
    page_server.start()
    rec = rr.RecordingStream("proxy_bench")
    rec.connect_grpc(grpc_url("127.0.0.1", grpc_port))
    rng = np.random.default_rng(0)
    direct_s, proxied_s, smallest = [], [], POINTS * 8 // 2  # the positions, half packed
    try:
        with sync_playwright() as playwright:
            browser = launch(playwright)
            page = browser.new_page()
            page.goto(page_server.url + "nothing")  # a document of the page's origin
            direct = f"http://127.0.0.1:{grpc_port}{READ_MESSAGES}"
            page.evaluate(READER, [direct, READ_MESSAGES, page_server.token])
            seen = {"direct": 0, "proxied": 0}
            for i in range(repeats + 1):  # the first warms both paths up
                points = rng.normal(size=(POINTS, 2)).astype(np.float32)
                start = time.time()
                rec.log(f"points/{i}", rr.Points2D(points))
                rec.flush()
                came = _wait_both(page, seen, smallest, timeout_s)
                if i > 0:
                    direct_s.append(came["direct"] - start)
                    proxied_s.append(came["proxied"] - start)
            browser.close()
    finally:
        rec.disconnect()
        page_server.close()
        viewer_server.terminate()
        viewer_server.wait(10)
    ratios = [p / d for p, d in zip(proxied_s, direct_s, strict=True)]
    return figure(
        "workbench_proxy_ratio",
        "ratio",
        ratios,
        points=POINTS,
        direct_median_ms=1000 * float(np.median(direct_s)),
        proxied_median_ms=1000 * float(np.median(proxied_s)),
        target=1.2,
    )


def _wait_both(page, seen: dict, smallest: int, timeout_s: float) -> dict[str, float]:
    """The second each stream's next large frame came; ``seen`` moves past it."""
    came: dict[str, float] = {}
    deadline = time.monotonic() + timeout_s
    while len(came) < 2:
        if time.monotonic() > deadline:
            raise RuntimeError(f"a message of {POINTS} points did not come: {came}")
        for stream in ("direct", "proxied"):
            if stream not in came:
                found = _arrival(page, stream, seen[stream], smallest)
                if found is not None:
                    seen[stream], came[stream] = found[0] + 1, found[1]
        time.sleep(0.005)
    return came
