"""Every file the package writes goes through garnet_viz.data.atomic: a write that is
interrupted leaves the old file as it was and no temporary file behind."""

import ast
import os
from pathlib import Path

import pandas as pd
import pytest

from garnet_viz.data.atomic import (
    copy_file_atomic,
    write_bytes_atomic,
    write_text_atomic,
    write_with,
)

PACKAGE = Path(__file__).resolve().parent.parent / "garnet_viz"
WRITER = PACKAGE / "data" / "atomic.py"

# methods that write to the path they are given (pandas' to_* return the text or bytes
# when given none, which is how the package hands them to the atomic writer)
PANDAS_WRITERS = {"to_csv", "to_parquet", "to_json", "to_excel", "to_feather", "to_pickle"}
ALWAYS_WRITES = {"write_text", "write_bytes", "imwrite", "tofile", "savetxt", "savez"}
# functions of a module that write a file (``dump``: json's, pickle's)
MODULE_WRITERS = {
    "shutil": {"copy", "copy2", "copyfile", "move"},
    "json": {"dump"},
    "pickle": {"dump"},
    "np": {"save", "savez_compressed"},
}
# writers of a destination argument that is fine when it is a buffer in memory or a
# temporary file of the atomic writer: the argument's position
DESTINATION_WRITERS = {"savefig": 0, "save": 0}


def _called(node: ast.Call) -> str:
    func = node.func
    return func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")


def _owner(node: ast.Call) -> str:
    func = node.func
    if isinstance(func, ast.Attribute) and isinstance(func.value, ast.Name):
        return func.value.id
    return ""


def _safe_names(tree: ast.AST) -> set[str]:
    """Names bound to a buffer in memory or to a temporary file of the atomic writer."""
    safe_calls = {"BytesIO", "StringIO", "temporary_beside", "replacing"}
    names = set()
    for node in ast.walk(tree):
        value = node.value if isinstance(node, ast.Assign) else None
        if isinstance(value, ast.Call) and _called(value) in safe_calls:
            names |= {t.id for t in node.targets if isinstance(t, ast.Name)}
        context = node.context_expr if isinstance(node, ast.withitem) else None
        if isinstance(context, ast.Call) and _called(context) in safe_calls:
            bound = node.optional_vars
            names |= {n.id for n in ast.walk(bound) if isinstance(n, ast.Name)} if bound else set()
    return names


def _writes_in_place(node: ast.Call, safe: set[str]) -> bool:
    name = _called(node)
    if name in PANDAS_WRITERS:
        return bool(node.args) or any(k.arg in ("path", "path_or_buf") for k in node.keywords)
    if name in ALWAYS_WRITES or name in MODULE_WRITERS.get(_owner(node), ()):
        return True
    if name == "copytree":  # writes with shutil.copy2 unless told otherwise
        return not any(k.arg == "copy_function" for k in node.keywords)
    if name in DESTINATION_WRITERS:
        # torch.save(obj, f) and np.save(f, a): the destination is another argument
        position = 1 if _owner(node) == "torch" else DESTINATION_WRITERS[name]
        if len(node.args) <= position:
            return bool(node.args)  # obj.save(): no destination, another kind of save
        target = node.args[position]
        return not (isinstance(target, ast.Name) and target.id in safe)
    if name == "open" and _owner(node) in ("", "io", "builtins"):
        mode = node.args[1] if len(node.args) > 1 else None
        mode = next((k.value for k in node.keywords if k.arg == "mode"), mode)
        return isinstance(mode, ast.Constant) and any(c in str(mode.value) for c in "wax+")
    if name == "open" and _owner(node) == "os":
        return any(
            isinstance(n, ast.Attribute) and n.attr in ("O_WRONLY", "O_RDWR", "O_CREAT")
            for n in ast.walk(node)
        )
    if name == "open":  # Path.open(mode)
        mode = node.args[0] if node.args else None
        mode = next((k.value for k in node.keywords if k.arg == "mode"), mode)
        return isinstance(mode, ast.Constant) and any(c in str(mode.value) for c in "wax+")
    return False


def direct_writes(path: Path) -> list[str]:
    """``file:line call`` of every write in a source file that does not go through the
    atomic writer."""
    tree = ast.parse(path.read_text())
    safe = _safe_names(tree)
    return [
        f"{path.name}:{node.lineno} {ast.unparse(node.func)}(...)"
        for node in ast.walk(tree)
        if isinstance(node, ast.Call) and _writes_in_place(node, safe)
    ]


def test_no_module_but_the_atomic_writer_writes_a_file_in_place():
    found = [
        f"{p.parent.relative_to(PACKAGE.parent)}/{w}"
        for p in sorted(PACKAGE.rglob("*.py"))
        if p != WRITER
        for w in direct_writes(p)
    ]
    assert not found, "written in place, not through garnet_viz.data.atomic:\n" + "\n".join(found)


@pytest.mark.parametrize(
    "source",
    [
        "table.to_csv(out / 'a.csv')",
        "table.to_parquet(path=cache)",
        "Path(out).write_text(text)",
        "figure.savefig(path, format='png')",
        "torch.save(state, path)",
        "rec.save(path)",
        "np.savez(path, a=a)",
        "np.save(buffer, a)",
        "shutil.copy(a, folder)",
        "json.dump(doc, handle)",
        "open(path, 'w')",
        "path.open(mode='ab')",
        "shutil.copytree(a, b)",
    ],
)
def test_the_scan_finds_a_write_in_place(tmp_path, source):
    module = tmp_path / "module.py"
    module.write_text(f"def f():\n    {source}\n")
    assert direct_writes(module), source


def test_the_scan_lets_writes_to_memory_and_to_the_atomic_writers_temporary_files_pass(tmp_path):
    module = tmp_path / "module.py"
    module.write_text(
        "def f():\n"
        "    buffer = io.BytesIO()\n"
        "    torch.save(state, buffer)\n"
        "    figure.savefig(buffer, format='svg')\n"
        "    write_text_atomic(out, table.to_csv(index=False))\n"
        "    tmp = temporary_beside(path)\n"
        "    rec.save(tmp)\n"
        "    with replacing(path) as part:\n"
        "        other.save(part)\n"
        "    open(path, 'rb')\n"
        "    shutil.copytree(a, b, copy_function=copy_file_atomic)\n"
    )
    assert direct_writes(module) == []


def leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


def test_a_writer_that_raises_leaves_the_old_file_and_no_temporary_file(tmp_path):
    target = tmp_path / "embeddings.parquet"
    pd.DataFrame({"x": [1.0, 2.0]}).to_parquet(target)  # the cache a previous run wrote
    before = target.read_bytes()

    def interrupted(tmp: Path) -> None:
        tmp.write_bytes(b"half a parquet file")
        raise KeyboardInterrupt  # Ctrl-C in the middle of writing

    with pytest.raises(KeyboardInterrupt):
        write_with(target, interrupted)
    assert target.read_bytes() == before
    assert leftovers(tmp_path) == []
    assert pd.read_parquet(target).x.tolist() == [1.0, 2.0]


def test_a_rename_that_fails_leaves_the_old_file_and_no_temporary_file(tmp_path, monkeypatch):
    import garnet_viz.data.atomic as atomic

    target = tmp_path / "evaluation.json"
    target.write_text('{"old": true}')

    def crash(*_):
        raise OSError("disk full")

    monkeypatch.setattr(atomic.os, "replace", crash)
    with pytest.raises(OSError, match="disk full"):
        write_text_atomic(target, '{"new": true}')
    assert target.read_text() == '{"old": true}'
    assert leftovers(tmp_path) == []


def test_a_finished_write_replaces_the_file_whole_with_a_new_files_permissions(tmp_path):
    target = tmp_path / "figure.png"
    target.write_bytes(b"old")
    write_with(target, lambda tmp: tmp.write_bytes(b"new figure"))
    assert target.read_bytes() == b"new figure"
    assert leftovers(tmp_path) == []
    mask = os.umask(0)
    os.umask(mask)
    assert target.stat().st_mode & 0o777 == 0o666 & ~mask


def test_a_copy_goes_by_way_of_a_temporary_file_and_keeps_the_modification_time(tmp_path):
    source = tmp_path / "a.pt"
    write_bytes_atomic(source, b"weights")
    os.utime(source, ns=(1_000_000_000, 1_000_000_000))
    (tmp_path / "out").mkdir()
    copied = copy_file_atomic(source, tmp_path / "out")
    assert copied == tmp_path / "out" / "a.pt"
    assert copied.read_bytes() == b"weights"
    assert copied.stat().st_mtime_ns == 1_000_000_000
    assert leftovers(tmp_path / "out") == []


def test_a_saved_recording_whose_logging_fails_leaves_the_old_file(tmp_path):
    import rerun as rr
    import rerun.blueprint as rrb

    from garnet_viz.viz.sinks import Sink
    from garnet_viz.viz.view import Recording, View, deliver_recordings

    target = tmp_path / "views.rrd"
    target.write_bytes(b"the recording of the last run")

    def log(rec: rr.RecordingStream) -> None:
        rec.log("points", rr.Points2D([[0, 0]]))
        raise RuntimeError("a view failed")

    view = View("broken", rrb.Spatial2DView(origin="/"), log)
    with pytest.raises(RuntimeError, match="a view failed"):
        deliver_recordings([Recording("broken", [view])], Sink("save", target))
    assert target.read_bytes() == b"the recording of the last run"
    assert leftovers(tmp_path) == []


def test_a_saved_recording_appears_whole_under_its_name_when_delivered(tmp_path):
    import rerun as rr
    import rerun.blueprint as rrb
    from rrd_table import recording_names

    from garnet_viz.viz.sinks import Sink
    from garnet_viz.viz.view import Recording, View, deliver_recordings

    target = tmp_path / "views.rrd"
    target.write_bytes(b"the recording of the last run")
    view = View("one", rrb.Spatial2DView(origin="/"), lambda r: r.log("p", rr.Points2D([[1, 2]])))
    deliver_recordings([Recording("one", [view])], Sink("save", target))
    assert recording_names(target) == ["one"]
    assert leftovers(tmp_path) == []
