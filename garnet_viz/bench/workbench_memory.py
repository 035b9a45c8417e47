"""The served workbench over a long session: its server's resident memory and threads
before and after hundreds of videos opened, as the page asks for them (each recording
fetched from the page's server, the session's recording connected to a viewer server).
Measured in a process of its own, so that nothing else this run made counts."""

from __future__ import annotations

import json
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

from garnet_viz.bench.measure import default_database_checkpoints, figure
from garnet_viz.pipeline.database import DEFAULT_ROOT

GROWTH_TARGET_MB = 150  # what hundreds of opened videos may add to the server


def _status() -> dict[str, float]:
    """This process's resident memory (MB) and threads (native ones included)."""
    fields = dict(line.split(":", 1) for line in Path("/proc/self/status").read_text().splitlines())
    return {"rss_mb": int(fields["VmRSS"].split()[0]) / 1024, "threads": int(fields["Threads"])}


def measure_workbench_server(root: Path, checkpoints: Path, count: int) -> dict:
    """In this process: the workbench served on ``root``, one video and the folds opened
    (rerun's runtime and the caches started), then ``count`` videos opened in turn, every
    test video once before any again; the memory and threads before and after, and how
    many recordings were made (the rest were kept ones)."""
    from garnet_viz.pipeline.annotation import AnnotationSession
    from garnet_viz.pipeline.models import open_networks
    from garnet_viz.pipeline.workbench import Workbench
    from garnet_viz.web.server import TOKEN_HEADER, session_servers

    session = AnnotationSession.open(root, checkpoints)
    workbench = Workbench(session, open_networks(session.db, checkpoints, session.seed))
    names = [v.sequence for v in workbench.videos()]
    with session_servers(session, workbench=workbench) as page:
        page.start()

        def fetch(name: str) -> None:
            url = f"{page.url}rrd/{name}.rrd"
            request = urllib.request.Request(url, headers={TOKEN_HEADER: page.token})
            with urllib.request.urlopen(request, timeout=120) as response:
                response.read()

        fetch(names[0])
        fetch("folds")
        time.sleep(1.0)  # the requests' threads end
        start, made = _status(), workbench.recent.builds
        for i in range(1, count + 1):
            fetch(names[i % len(names)])
        time.sleep(1.0)
        after, made = _status(), workbench.recent.builds - made
    return {"start": start, "after": after, "made": made, "test_videos": len(names)}


def bench_workbench_server_memory(
    count: int = 300, root: Path | None = None, checkpoints: Path | None = None
) -> dict | None:
    """The workbench server's memory after ``count`` videos opened, on the default
    database with its networks (or ``root`` and ``checkpoints``); None where they are
    missing or where /proc is (not Linux)."""
    if root is None:
        found = default_database_checkpoints()
        if not found:
            return None
        root, checkpoints = DEFAULT_ROOT, found[0].parent
    if not Path("/proc").is_dir():
        return None
    script = (
        "import json, sys; from pathlib import Path; "
        "from garnet_viz.bench.workbench_memory import measure_workbench_server as m; "
        "print(json.dumps(m(Path(sys.argv[1]), Path(sys.argv[2]), int(sys.argv[3]))))"
    )
    done = subprocess.run(
        [sys.executable, "-c", script, str(root), str(checkpoints), str(count)],
        check=True,
        capture_output=True,
        text=True,
    )
    found = json.loads(done.stdout.strip().splitlines()[-1])
    start, after = found["start"], found["after"]
    return figure(
        f"workbench_server_memory_after_{count}_mb",
        "MB",
        [after["rss_mb"]],
        root=str(root),
        opened=count,
        made=found["made"],
        test_videos=found["test_videos"],
        start_mb=round(start["rss_mb"], 1),
        target_mb=round(start["rss_mb"] + GROWTH_TARGET_MB, 1),
        threads_start=start["threads"],
        threads_after=after["threads"],
        within_target=after["rss_mb"] <= start["rss_mb"] + GROWTH_TARGET_MB
        and after["threads"] <= start["threads"],
    )
