"""The app as a user runs it on the default database: second starts, the served views, the
annotation page's click, peak memory, the recorded training time. Each needs the default
database and its networks (``python app.py`` makes them) and runs the app as its own
process, as a user does."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from garnet_viz.bench.measure import (
    default_database_checkpoints,
    figure,
    process_cpu_percent,
    seconds,
)
from garnet_viz.data.atomic import copy_file_atomic
from garnet_viz.pipeline.database import DEFAULT_ROOT


def _interrupt(process: subprocess.Popen) -> bool:
    """Stop a started app with SIGTERM, which it takes as Ctrl-C (and which reaches it
    also where the bench was started with SIGINT ignored, as a background job is); True
    where it ended within 30 s, else it is killed (a stuck stop is a finding, not a lost
    run) and False."""
    process.send_signal(signal.SIGTERM)
    try:
        process.wait(30)
        return True
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait()
        return False


def _no_display() -> dict[str, str]:
    """This process's environment without a display, as on a server: the app then serves
    the workbench instead of spawning the native viewer."""
    return {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}


def run_app(*args: str) -> None:
    """``python app.py ARGS`` as its own process (its imports counted, as a user waits for
    them), failing loudly where it fails."""
    subprocess.run(
        [sys.executable, "-m", "garnet_viz.cli", "app", *args], check=True, capture_output=True
    )


def bench_app_second_start(repeats: int) -> dict | None:
    """``python app.py`` with everything already made, to the views saved; None when the
    default database and its checkpoints are not there (run ``python app.py`` once)."""
    root = DEFAULT_ROOT
    if not default_database_checkpoints():
        return None
    with tempfile.TemporaryDirectory() as folder:
        args = ["--save", str(Path(folder) / "app.rrd"), "--results", str(Path(folder))]
        run_app(*args)  # makes sure the embedding cache is warm
        samples = seconds(lambda: run_app(*args), repeats)
    return figure(
        "app_second_start_s", "s", samples, root=str(root), views="saved .rrd", process="new"
    )


def bench_annotate_click_to_map(repeats: int) -> dict | None:
    """The annotation page's bin change: the page's request, the new label version, the
    weight maps of every fold recomputed and re-logged to a served viewer and flushed,
    to the page's answer. On a copy of the default database (its labels untouched);
    None where it or its checkpoints are missing."""
    import shutil
    import urllib.request

    from garnet_viz.pipeline.annotation import AnnotationSession
    from garnet_viz.web.server import TOKEN_HEADER, session_servers

    checkpoints = default_database_checkpoints()
    if not checkpoints:
        return None
    with tempfile.TemporaryDirectory() as folder:
        root = Path(folder) / "db"
        shutil.copytree(
            DEFAULT_ROOT,
            root,
            ignore=shutil.ignore_patterns("labels"),
            copy_function=copy_file_atomic,
        )
        session = AnnotationSession.open(root, checkpoints[0].parent)
        garment = sorted(session.version.labels.weight)[0]
        first = session.version.labels.weight[garment]
        other = next(b for b in session.task.classes if b != first)
        samples = []
        with session_servers(session) as page:
            page.start()
            for i in range(repeats):
                body = json.dumps({"garment": garment, "bin": (other, first)[i % 2]}).encode()
                headers = {TOKEN_HEADER: page.token, "Content-Type": "application/json"}
                request = urllib.request.Request(page.url + "api/set_bin", body, headers)
                start = time.perf_counter()
                with urllib.request.urlopen(request, timeout=60) as response:
                    answer = json.loads(response.read())
                samples.append(time.perf_counter() - start)
                assert answer["version"]["number"] == i + 2
    folds = [m.fold for m in session.weight.maps]
    frames = sum(len(m.train) + len(m.test) for m in session.weight.maps) // len(folds)
    return figure(
        "annotate_click_to_map_s", "s", samples, root=str(DEFAULT_ROOT), folds=folds, frames=frames
    )


def bench_peak_memory() -> dict | None:
    """Peak resident memory of indexing and embedding the default database with its
    checkpoints, cold cache, in a child process; None where they do not exist yet or
    where /proc is missing (not Linux)."""
    root, found = DEFAULT_ROOT, default_database_checkpoints()
    if not found or not Path("/proc").is_dir():
        return None
    with tempfile.TemporaryDirectory() as folder:
        for path in found:
            copy_file_atomic(path, folder)
        # The child reports its own VmHWM: the peak of its memory since its exec. (Its
        # rusage maxrss would also count the parent's size at the fork.)
        embed = ["embed", str(root), "--checkpoints", folder]
        script = (
            "import sys; from garnet_viz.cli import main; rc = main(sys.argv[1:]); "
            "print(open('/proc/self/status').read()); sys.exit(rc)"
        )
        done = subprocess.run(
            [sys.executable, "-c", script, *embed], check=True, capture_output=True, text=True
        )
    line = next(x for x in done.stdout.splitlines() if x.startswith("VmHWM:"))
    peak_mb = int(line.split()[1]) / 1024
    return figure(
        "peak_memory_index_embed_mb",
        "MB",
        [peak_mb],
        root=str(root),
        checkpoints=len(found),
        frames="all depth frames",
    )


DEFAULT_NETWORKS = 8  # 2 tasks x the 4 leave-one-garment-out folds of the paper


TRAINING_TARGET_S = 1800  # the target for those 8 default networks, on 2 cores


def recorded_training_check() -> dict | None:
    """The seconds the default database's networks spent in their epochs, as each checkpoint
    recorded them while it trained (a full training is too long to repeat here), against
    the 30-minute target for the 8; None where there are no checkpoints yet."""
    from garnet_viz.model.checkpoints import read_checkpoint_meta

    found = default_database_checkpoints()
    if not found:
        return None
    seconds = {path.name: read_checkpoint_meta(path).train_seconds for path in found}
    total = sum(seconds.values())
    return {
        "networks": len(seconds),
        "train_seconds": seconds,
        "total_s": total,
        "target_s": TRAINING_TARGET_S,
        "within_target": len(seconds) == DEFAULT_NETWORKS and total <= TRAINING_TARGET_S,
        "note": "epochs only, as recorded in each checkpoint; loading the frames excluded",
    }


def bench_inspection_all_folds(repeats: int) -> list[dict] | None:
    """``python app.py --all-folds`` with everything made: every test sequence of the four
    folds saved as recordings, the start time and the file's size; None without the
    default database's four folds of checkpoints."""
    if len(default_database_checkpoints()) < 8:
        return None
    with tempfile.TemporaryDirectory() as folder:
        rrd = Path(folder) / "app.rrd"
        args = ["--all-folds", "--save", str(rrd), "--results", folder]
        run_app(*args)  # a warm embedding cache
        samples = seconds(lambda: run_app(*args), repeats)
        size_mb = rrd.stat().st_size / 1e6
    return [
        figure("app_second_start_all_folds_s", "s", samples, sequences=200, views="saved .rrd"),
        figure("app_all_folds_rrd_mb", "MB", [size_mb], sequences=200),
    ]


def bench_app_serve_all_folds(repeats: int, measure_s: float = 10.0) -> list[dict] | None:
    """``python app.py --all-folds --serve`` as a user runs it (a new process, everything
    made): the time until it prints the viewer's address, that is until every recording
    has been sent; then the CPU of the app and its viewer server together while idle, and
    how many runs did not end within 30 s of Ctrl-C (killed then, and counted).
    None without the default database's four folds of checkpoints."""
    from garnet_viz.viz.sinks import free_port

    if len(default_database_checkpoints()) < 8 or not Path("/proc").is_dir():
        return None
    starts, idle, stuck = [], [], 0
    with tempfile.TemporaryDirectory() as folder:
        for _ in range(repeats):
            ports = ["--web-port", str(free_port()), "--grpc-port", str(free_port())]
            command = [sys.executable, "app.py", "--all-folds", "--serve", *ports]
            start = time.perf_counter()
            app = subprocess.Popen(
                [*command, "--results", folder], stdout=subprocess.PIPE, text=True
            )
            try:
                for line in app.stdout:
                    if line.startswith("serving the viewer at"):
                        break
                starts.append(time.perf_counter() - start)
                time.sleep(3.0)  # settle
                idle.append(process_cpu_percent(app.pid, measure_s, children=True))
            finally:
                stuck += not _interrupt(app)
    return [
        figure(
            "app_serve_all_folds_to_views_s",
            "s",
            starts,
            sequences=200,
            folds=4,
            ctrl_c_exits_over_30_s=stuck,
        ),
        figure("app_serve_idle_cpu_percent", "% of a core", idle, measured_s=measure_s, folds=4),
    ]


def bench_workbench_sequence(repeats: int) -> dict | None:
    """The workbench's answer to a click on a video, server side: that sequence's recording
    made from the cached points (its frames read, both maps, its decisions, logged as .rrd
    bytes), one video after another; None without the default database's networks."""
    from garnet_viz.pipeline.annotation import AnnotationSession
    from garnet_viz.pipeline.models import open_networks
    from garnet_viz.pipeline.workbench import Workbench

    checkpoints = default_database_checkpoints()
    if not checkpoints:
        return None
    session = AnnotationSession.open(DEFAULT_ROOT, checkpoints[0].parent)
    networks = open_networks(session.db, checkpoints[0].parent, session.seed)
    workbench = Workbench(session, networks)
    videos = workbench.videos()
    names = [v.sequence for v in videos[:repeats]]
    samples = [seconds(lambda n=n: workbench.sequence_rrd(n), 1)[0] for n in names]
    folds = sorted({v.fold for v in videos})
    return figure(
        "workbench_sequence_recording_s", "s", samples, folds=folds, test_videos=len(videos)
    )


def _seconds_to_line(command: list[str], starts: str) -> float:
    """Seconds from starting ``command`` (a new process with no display) to its first
    output line that starts with ``starts``; then it is stopped with Ctrl-C."""
    start = time.perf_counter()
    process = subprocess.Popen(command, stdout=subprocess.PIPE, text=True, env=_no_display())
    try:
        for line in process.stdout:
            if line.startswith(starts):
                return time.perf_counter() - start
        raise RuntimeError(f"{' '.join(command)} ended without printing {starts!r}")
    finally:
        _interrupt(process)


def bench_workbench_second_start(
    repeats: int, *, root: Path | None = None, checkpoints: Path | None = None
) -> list[dict] | None:
    """The workbench page's second start, to its printed address, as a user starts it on a
    machine with no display: ``python app.py --all-folds`` and ``garnet-viz workbench``
    on the default database with its four folds' networks (everything already made; the
    first run of each warms the caches). None without those networks. ``root`` and
    ``checkpoints``: another database and its networks (the tests' tiny one, where the
    default database is not made)."""
    from garnet_viz.viz.sinks import free_port

    if root is None and len(default_database_checkpoints()) < 8:
        return None
    root, checkpoints = root or DEFAULT_ROOT, checkpoints or Path("checkpoints")
    folds = len(list(Path(checkpoints).glob("shape_fold*_cpu_depth.pt")))
    given = ["--checkpoints", str(checkpoints)]
    figures = []
    with tempfile.TemporaryDirectory() as folder:
        commands = {
            "app_all_folds_workbench_second_start_s": [
                *(sys.executable, "app.py", "--all-folds", "--results", folder),
                *("--root", str(root), *given),
            ],
            "workbench_second_start_s": [
                *(sys.executable, "-m", "garnet_viz.cli", "workbench", str(root), *given)
            ],
        }
        for name, command in commands.items():
            runs = []
            for _ in range(repeats + 1):
                ports = ["--port", str(free_port()), "--grpc-port", str(free_port())]
                runs.append(_seconds_to_line([*command, *ports], "the workbench of"))
            figures.append(figure(name, "s", runs[1:], root=str(root), folds=folds, process="new"))
    return figures


def bench_app_first_run() -> list[dict]:
    """``python app.py`` as on a fresh clone (install excluded): in a new folder, with no
    database and no networks, on a machine with no display. The seconds to the first
    capture's frames sent to the viewer, and to the workbench's address (both tasks'
    views of fold 1 ready). 8-12 minutes on 2 cores."""
    from garnet_viz.viz.sinks import free_port

    with tempfile.TemporaryDirectory() as folder:
        ports = ["--port", str(free_port()), "--web-port", str(free_port())]
        ports += ["--grpc-port", str(free_port())]
        command = [sys.executable, "-m", "garnet_viz.cli", "app", *ports]
        start = time.perf_counter()
        app = subprocess.Popen(
            command, cwd=folder, stdout=subprocess.PIPE, text=True, env=_no_display()
        )
        marks = {}
        try:
            for line in app.stdout:
                if "the first capture is in the viewer" in line:
                    marks.setdefault("app_first_frames_s", time.perf_counter() - start)
                if line.startswith("the workbench of"):
                    marks["app_first_full_views_s"] = time.perf_counter() - start
                    break
        finally:
            _interrupt(app)
    inputs = {"database": "simulated default, made in the run", "folds": [1], "display": None}
    return [figure(name, "s", [value], **inputs) for name, value in marks.items()]
