"""The workbench's recordings over many opens: made without leaving a recording stream's
threads behind, the same as rerun's own ``send_blueprint`` makes them, and the last few
kept until the labels change."""

import re
from pathlib import Path

import pytest
import rerun as rr
from rrd_table import read_rrd
from trained_fixture import workbench_of

from garnet_viz.pipeline import workbench as workbench_module
from garnet_viz.pipeline.annotation import AnnotationSession
from garnet_viz.pipeline.page_state import page_json
from garnet_viz.pipeline.views import sequence_view_on
from garnet_viz.pipeline.workbench import RECENT_RECORDINGS, RecentRecordings
from garnet_viz.viz.blueprints import STILL, blueprint
from garnet_viz.viz.view import recording

STATUS = Path("/proc/self/status")
UUID = re.compile(r"[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}")


@pytest.fixture(scope="module")
def workbench(trained):
    root, checkpoints = trained
    return workbench_of(AnnotationSession.open(root, checkpoints), checkpoints)


@pytest.fixture
def counted(monkeypatch):
    """How many sequence views the workbench made (each a recording made anew)."""
    made = []

    def counting(*args, **kwargs):
        made.append(args[1])
        return sequence_view_on(*args, **kwargs)

    monkeypatch.setattr(workbench_module, "sequence_view_on", counting)
    return made


def threads() -> int:
    """The threads of this process, native ones included (rerun's are)."""
    line = next(x for x in STATUS.read_text().splitlines() if x.startswith("Threads:"))
    return int(line.split()[1])


def names(workbench) -> list[str]:
    return [v["sequence"] for v in page_json(workbench.videos())]


@pytest.mark.skipif(not STATUS.is_file(), reason="threads counted from /proc (Linux)")
def test_thirty_sequence_recordings_leave_the_thread_count_where_it_was(workbench, counted):
    videos = names(workbench)
    assert len(videos) > RECENT_RECORDINGS  # opened in turn, none is kept when it comes back
    workbench.sequence_rrd(videos[0])  # rerun's own runtime starts with the first
    workbench.folds_rrd()
    before = threads()
    for i in range(1, 31):
        assert workbench.sequence_rrd(videos[i % len(videos)]).startswith(b"RRF2")
    workbench.folds_rrd()
    assert len(counted) == 1 + 30  # every open made its recording
    assert threads() <= before + 2  # rerun 0.41 left 4 for each recording


def rerun_own_bytes(name: str, view) -> bytes:
    """The recording made with rerun's ``send_blueprint``, as the workbench made it before."""
    rec = recording(name)
    storage = rec.memory_recording()
    layout = blueprint(view.layout, play_state=STILL)
    rec.send_blueprint(layout, make_active=True, make_default=True)
    view.log(rec)
    rec.flush()
    data = storage.drain_as_bytes()
    rec.disconnect()
    return data


def layout_rows(path: Path) -> list[str]:
    """Every row of a file's blueprint, its ids (random in every layout) masked."""
    reader = rr.chunk.RrdReader(path)
    rows = []
    for chunk in reader.stream(store=reader.blueprints()[0]).to_chunks():
        for row in chunk.to_record_batch().to_pylist():
            cells = sorted(
                (k, v)
                for k, v in row.items()
                if k not in ("rerun.controls.RowId", "log_time", "ViewportBlueprint:root_container")
            )
            rows.append(UUID.sub("<id>", f"{chunk.entity_path} {cells}"))
    return sorted(rows)


def test_a_sequence_recording_holds_what_rerun_own_blueprint_sending_gives(workbench, tmp_path):
    session = workbench.session
    sequence = names(workbench)[0]
    maps = {m.task: m for m in session.shape.maps + session.weight.maps if m.tests(sequence)}
    view = sequence_view_on(session.db, sequence, maps, session.rules)
    ours, theirs = tmp_path / "ours.rrd", tmp_path / "theirs.rrd"
    ours.write_bytes(workbench_module.recording_bytes(sequence, [view], play_state=STILL))
    theirs.write_bytes(rerun_own_bytes(sequence, view))
    assert layout_rows(ours) == layout_rows(theirs)
    assert len(layout_rows(ours)) > 10  # the sequence's panels, not an empty layout
    a, b = read_rrd(ours), read_rrd(theirs)
    assert list(a.columns) == list(b.columns)
    kept = [c for c in a.columns if c != "log_time"]
    assert a[kept].astype(str).equals(b[kept].astype(str))


def test_a_second_open_returns_the_kept_recording_without_making_it_again(workbench, counted):
    workbench.recent = RecentRecordings()
    videos = names(workbench)
    first = workbench.sequence_rrd(videos[0])
    assert workbench.sequence_rrd(videos[0]) is first
    assert counted == [videos[0]]
    newest = [workbench.sequence_rrd(n) for n in videos[1 : RECENT_RECORDINGS + 1]][-1]
    assert workbench.sequence_rrd(videos[RECENT_RECORDINGS]) is newest
    assert len(counted) == 1 + RECENT_RECORDINGS
    # as many others opened since: the first one was let go, and is made again
    assert workbench.sequence_rrd(videos[0]) is not first
    assert counted[-1] == videos[0]


def info_text(data: bytes, tmp_path: Path) -> str:
    path = tmp_path / "info.rrd"
    path.write_bytes(data)
    return read_rrd(path)["/info/sequence:TextDocument:text"].dropna().iloc[-1][0]


def test_a_relabel_makes_the_kept_recordings_again_under_the_new_labels(
    trained_copy, counted, tmp_path
):
    root, checkpoints = trained_copy
    workbench = workbench_of(AnnotationSession.open(root, checkpoints), checkpoints)
    session = workbench.session
    sequence = names(workbench)[0]
    garment = session.db.index.sequences.loc[sequence].garment_id
    old = session.version.labels.weight[garment]
    new = next(b for b in session.task.classes if b != old)
    first = workbench.sequence_rrd(sequence)
    assert f"weight bin {old}" in info_text(first, tmp_path)
    assert page_json(session.set_bin(garment, new))["version"]["number"] == 2
    relabelled = workbench.sequence_rrd(sequence)
    assert counted == [sequence, sequence]
    assert f"weight bin {new}" in info_text(relabelled, tmp_path)
    assert workbench.sequence_rrd(sequence) is relabelled  # kept again, under version 2
    session.undo()
    assert f"weight bin {old}" in info_text(workbench.sequence_rrd(sequence), tmp_path)
    assert len(counted) == 3


def test_toggling_the_test_decisions_twenty_times_leaves_no_thread_behind(trained):
    from garnet_viz.web.server import session_servers

    session = AnnotationSession.open(*trained)
    with session_servers(session):
        session.show_test_decisions(True)  # the first layout sent: streams settle
        before = threads()
        for k in range(20):
            session.show_test_decisions(k % 2 == 0)
        after = threads()
    assert after <= before + 2, f"{before} threads before 20 layouts, {after} after"
