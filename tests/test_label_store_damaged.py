"""A damaged or hand-edited label store is refused in one line naming the file and what is
wrong (exit 2), and nothing is written; reading never writes; version numbers have no
ceiling; what a killed edit leaves is cleaned by the next one, and ``--list`` names the
versions that were never current. Each store is built here."""

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from garnet_viz.cli import main
from garnet_viz.data.label_store import LabelStore, labels_payload, with_overrides
from garnet_viz.data.labels import LabelSet

LABELS = LabelSet(
    {
        "jeans_1": "heavy",
        "jeans_2": "medium",
        "towels_1": "light",
        "towels_2": "heavy",
        "shirts_1": "light",
        "shirts_2": "medium",
    },
    "grams",
    (175.0, 300.0),
    {"jeans_1": 400, "jeans_2": 250, "towels_1": 90, "towels_2": 320, "shirts_1": 150},
)
TESTS = Path(__file__).resolve().parent


def two_versions(root: Path) -> LabelStore:
    """``root/labels`` holding v1 and v2 (current)."""
    store = LabelStore(root / "labels")
    store.commit(LABELS, "initial")
    store.commit(with_overrides(LABELS, {"towels_1": "medium"}), "thick towel")
    return store


def snapshot(folder: Path) -> dict[str, bytes | None]:
    """Every file and folder of ``folder`` with its bytes: what a command may not change."""
    return {
        str(p.relative_to(folder)): None if p.is_dir() else p.read_bytes()
        for p in sorted(folder.rglob("*"))
    }


def relabel(root: Path, *args: str) -> list[str]:
    return ["relabel", str(root), *args]


COMMANDS = {
    "--list": ("--list",),
    "--show 2": ("--show", "2"),
    "an edit": ("--set", "towels_2=medium", "--no-recompute"),
}


def version_doc(store: LabelStore, number: int) -> dict:
    return json.loads((store.folder / f"v{number:04d}.json").read_text())


def with_labels(**changes):
    """A damage that changes fields of the newest version's labels (None: removes one)."""

    def damage(store: LabelStore) -> None:
        doc = version_doc(store, 2)
        labels = json.loads(doc["labels"])
        for key, value in changes.items():
            if value is None:
                del labels[key]
            else:
                labels[key] = value
        doc["labels"] = json.dumps(labels)
        (store.folder / "v0002.json").write_text(json.dumps(doc))

    return damage


def without(key: str):
    def damage(store: LabelStore) -> None:
        doc = version_doc(store, 2)
        del doc[key]
        (store.folder / "v0002.json").write_text(json.dumps(doc))

    return damage


def set_field(key: str, value):
    def damage(store: LabelStore) -> None:
        doc = version_doc(store, 2) | {key: value}
        (store.folder / "v0002.json").write_text(json.dumps(doc))

    return damage


def newest_is(text: str):
    def damage(store: LabelStore) -> None:
        (store.folder / "v0002.json").write_text(text)

    return damage


def head_is(data: bytes | None):
    def damage(store: LabelStore) -> None:
        head = store.folder / "HEAD"
        head.unlink()
        if data is None:
            head.mkdir()
        else:
            head.write_bytes(data)

    return damage


VERSION = "v0002.json"
DAMAGES = {  # name -> (damage, the file named, what the line says is wrong)
    "the newest version is []": (newest_is("[]"), VERSION, "holds a list"),
    'the newest version is {"labels": 5}': (
        newest_is('{"labels": 5}'),
        VERSION,
        "no parent, time, note",
    ),
    'its weights are ["a"]': (with_labels(weight=["a"]), VERSION, "its weight bins are a list"),
    "100,000 nested [": (newest_is("[" * 100_000), VERSION, "nest too deep"),
    "its grams are strings": (
        with_labels(grams={"jeans_1": "400"}),
        VERSION,
        "its grams are an object",
    ),
    "it has no thresholds": (with_labels(thresholds=None), VERSION, "have no thresholds"),
    "it has no parent": (without("parent"), VERSION, "no parent"),
    "its labels are the number 5": (set_field("labels", 5), VERSION, "labels are the value 5"),
    "an unknown bin": (with_labels(weight={"jeans_1": "huge"}), VERSION, "'huge' not in"),
    "not JSON": (newest_is("{labels"), VERSION, "are not JSON"),
    "HEAD is a folder": (head_is(None), "HEAD", "is a folder"),
    "HEAD holds abc": (head_is(b"abc\n"), "HEAD", "holds 'abc'"),
    "HEAD holds nothing": (head_is(b""), "HEAD", "holds ''"),
    "HEAD holds binary bytes": (head_is(bytes(range(256))), "HEAD", "not a version number"),
    "HEAD holds 5,000 digits": (head_is(b"7" * 5000), "HEAD", "holds 5000 bytes, not a"),
    "HEAD names no stored version": (head_is(b"7\n"), "HEAD", "names version 7"),
    "HEAD is missing": (lambda store: (store.folder / "HEAD").unlink(), "HEAD", "is missing"),
}


@pytest.mark.parametrize("command", COMMANDS, ids=COMMANDS.keys())
@pytest.mark.parametrize("case", DAMAGES, ids=DAMAGES.keys())
def test_a_damaged_store_is_one_line_naming_the_file_exit_2_nothing_written(
    tmp_path, capsys, case, command
):
    damage, name, said = DAMAGES[case]
    store = two_versions(tmp_path)
    damage(store)
    before = snapshot(store.folder)
    capsys.readouterr()
    assert main(relabel(tmp_path, *COMMANDS[command])) == 2
    out = capsys.readouterr()
    error = out.err
    assert error.count("\n") == 1 and str(store.folder / name) in error, error
    assert said in error and "Traceback" not in error, error
    assert snapshot(store.folder) == before


@pytest.mark.parametrize("case", [c for c in DAMAGES if c.startswith("HEAD")])
def test_a_broken_head_is_reported_with_how_to_mend_it(tmp_path, capsys, case):
    damage, _, _ = DAMAGES[case]
    damage(two_versions(tmp_path))
    assert main(relabel(tmp_path, "--list")) == 2
    error = capsys.readouterr().err
    assert "write the current version's number into it (2 version(s) stored, v1 to v2; " in error
    assert "the newest is 2; each vNNNN.json says its time and note); nothing was written" in error


def test_reading_an_empty_store_writes_nothing(tmp_path, capsys):
    (tmp_path / "depth").mkdir()  # a database root without labels
    assert main(relabel(tmp_path, "--list")) == 0
    assert "no label versions" in capsys.readouterr().out
    assert not (tmp_path / "labels").exists()


def test_version_numbers_have_no_ceiling(tmp_path, capsys):
    store = two_versions(tmp_path)
    doc = version_doc(store, 2) | {"version": 9999, "parent": 2}
    (store.folder / "v9999.json").write_text(json.dumps(doc))
    (store.folder / "HEAD").write_text("9999\n")
    for _ in range(2):
        assert main(relabel(tmp_path, "--set", "jeans_2=light", "--no-recompute")) == 0
        assert main(relabel(tmp_path, "--set", "jeans_2=medium", "--no-recompute")) == 0
    assert store.numbers() == [1, 2, 9999, 10000, 10001, 10002, 10003]
    assert [store.read(n).parent for n in store.numbers()[2:]] == [2, 9999, 10000, 10001, 10002]
    assert (store.folder / "v10000.json").is_file() and store.head() == 10003
    capsys.readouterr()
    assert main(relabel(tmp_path, "--list")) == 0
    listing = capsys.readouterr().out.splitlines()
    rows = {row[2:].split()[0]: row for row in listing}
    assert list(rows) == ["v1", "v2", "v9999", "v10000", "v10001", "v10002", "v10003"]
    assert "parent 9999" in rows["v10000"] and rows["v10003"].startswith("* v10003")


KILLED_EDIT = """
import os, signal, sys
import garnet_viz.data.atomic as atomic
import garnet_viz.data.label_store as label_store
from garnet_viz.cli import main

where = sys.argv[2]
if where == "before HEAD":  # the version written, HEAD not yet moved
    write = label_store.write_text_atomic
    def killed(path, text):
        if path.name == "HEAD":
            os.kill(os.getpid(), signal.SIGKILL)
        write(path, text)
    label_store.write_text_atomic = killed
else:  # the temporary file of ``where`` written, not yet renamed into place
    commit = atomic.commit_temporary
    def killed(tmp, path):
        if os.path.basename(path) == where:
            os.kill(os.getpid(), signal.SIGKILL)
        commit(tmp, path)
    atomic.commit_temporary = killed
main(["relabel", sys.argv[1], "--set", "towels_2=medium", "--no-recompute"])
"""


def killed_edit(root: Path, where: str) -> None:
    """An edit killed (SIGKILL) at ``where``: "before HEAD", or while writing that file."""
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(TESTS.parent), os.environ.get("PYTHONPATH", "")]),
    }
    done = subprocess.run(
        [sys.executable, "-c", KILLED_EDIT, str(root), where], env=env, timeout=120
    )
    assert done.returncode == -signal.SIGKILL


def test_a_killed_edit_leaves_a_version_never_current_and_temporaries_the_next_edit_removes(
    tmp_path, capsys
):
    store = two_versions(tmp_path)
    killed_edit(tmp_path, "v0003.json")  # a temporary of v3 left
    assert len(store.temporaries()) == 1
    killed_edit(tmp_path, "before HEAD")  # that temporary removed, v3 written, HEAD still 2
    assert store.temporaries() == [] and store.numbers() == [1, 2, 3]
    killed_edit(tmp_path, "HEAD")  # v4 written, a temporary of HEAD left
    assert store.head() == 2 and store.numbers() == [1, 2, 3, 4]
    assert [p.name.split(".")[1] for p in store.temporaries()] == ["HEAD"]
    capsys.readouterr()
    assert main(relabel(tmp_path, "--list")) == 0
    listing = capsys.readouterr().out
    assert "v3  parent 2" in listing and "  (never current)" in listing
    assert "never current: v3, v4 (an edit stopped" in listing
    assert "1 temporary file(s) of edits that did not finish" in listing
    assert len(store.temporaries()) == 1  # reading removes nothing
    assert main(relabel(tmp_path, "--set", "towels_2=medium", "--no-recompute")) == 0
    assert store.head() == 5 and store.read(5).parent == 2
    assert store.temporaries() == [] and store.numbers() == [1, 2, 3, 4, 5]
    assert store.never_current() == [3, 4]
    assert labels_payload(store.read(3).labels) == labels_payload(store.read(5).labels)
