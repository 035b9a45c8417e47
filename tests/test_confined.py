"""The frame server serves only regular files inside the database root, checked when each
is opened: a frame replaced by a link to a file elsewhere, a FIFO or a folder after the
server started is 404, and a link out of the root present at start is not indexed. Every
request goes to a real server on 127.0.0.1."""

import contextlib
import os
import time
from pathlib import Path

import pytest
from test_server import GRPC, get
from trained_fixture import copy_trained

from garnet_viz.data.confined import read_confined
from garnet_viz.data.index import index_database
from garnet_viz.pipeline.annotation import AnnotationSession
from garnet_viz.web.server import TOKEN_HEADER, AnnotationServer

SECRET = b"not a frame of the database: a secret of the machine"


@contextlib.contextmanager
def serving(root: Path, checkpoints: Path):
    """The Annotate tab's server of a database, on 127.0.0.1."""
    server = AnnotationServer(AnnotationSession.open(root, checkpoints), GRPC)
    server.start()
    try:
        yield server
    finally:
        server.close()


@pytest.fixture(scope="module")
def copied(trained, tmp_path_factory):
    return copy_trained(trained, tmp_path_factory.mktemp("confined"))


@pytest.fixture(scope="module")
def page(copied):
    with serving(*copied) as server:
        yield server


@pytest.fixture(scope="module")
def secret(copied, tmp_path_factory) -> Path:
    """A PNG outside the database that a link could lead to: a frame's image, the
    ``SECRET`` bytes after it (a PNG reader stops before them, the server would not)."""
    path = tmp_path_factory.mktemp("elsewhere") / "secret.png"
    path.write_bytes(next((copied[0] / "depth").glob("*.png")).read_bytes() + SECRET)
    return path


def frame(server: AnnotationServer, number: int, modality: str = "depth") -> tuple[str, Path]:
    """The URL and file of one indexed frame (frame ``number`` of the first sequence)."""
    sequence = str(server.session.db.index.sequences.index[0])
    url = server.frame_url(modality, sequence, number)
    return url, server.frames.frame_file(modality, sequence, number)


def fetch(server: AnnotationServer, path: str) -> tuple[int, bytes]:
    """A GET of ``path`` with the session's token, as the page's scripts send it."""
    return get(server, path, {TOKEN_HEADER: server.token})


def replace_with_link(file: Path, target: Path | str) -> None:
    link = file.with_name(f".{file.name}.link")
    link.symlink_to(target)
    os.replace(link, file)


def test_an_indexed_frame_is_served_byte_for_byte(page):
    url, file = frame(page, 1)
    assert fetch(page, url) == (200, file.read_bytes())


@pytest.mark.parametrize("number, outside", [(2, "secret"), (3, "/etc/passwd")])
def test_a_frame_replaced_by_a_link_out_of_the_root_after_start_is_404(
    page, secret, number, outside
):
    url, file = frame(page, number)
    replace_with_link(file, secret if outside == "secret" else outside)
    status, body = fetch(page, url)
    assert status == 404 and SECRET not in body and b"root:" not in body


def test_a_frame_replaced_by_a_fifo_is_404_at_once(page):
    url, file = frame(page, 4)
    file.unlink()
    os.mkfifo(file)
    start = time.monotonic()
    assert fetch(page, url)[0] == 404
    assert time.monotonic() - start < 10  # not held open waiting for a writer


def test_a_frame_replaced_by_a_folder_is_404(page):
    url, file = frame(page, 5)
    file.unlink()
    file.mkdir()
    assert fetch(page, url)[0] == 404


def test_a_frame_replaced_by_a_link_to_another_frame_of_the_root_is_that_frame(page):
    url, file = frame(page, 6)
    _, other = frame(page, 7)
    replace_with_link(file, other)
    assert fetch(page, url) == (200, other.read_bytes())


def test_a_modality_folder_swapped_for_a_link_out_of_the_root_is_404(trained, tmp_path, secret):
    root, checkpoints = copy_trained(trained, tmp_path)
    with serving(root, checkpoints) as server:
        url, file = frame(server, 1, "rgb")
        elsewhere = tmp_path / "elsewhere"
        os.replace(root / "rgb", elsewhere)
        (elsewhere / file.name).write_bytes(SECRET)  # the same name, outside the root
        (root / "rgb").symlink_to(elsewhere)
        status, body = fetch(server, url)
        assert status == 404 and SECRET not in body


def test_a_link_out_of_the_root_present_at_start_is_not_indexed_and_is_404(
    trained, tmp_path, secret
):
    root, checkpoints = copy_trained(trained, tmp_path)
    index = index_database(root)
    sequence = str(index.sequences.index[0])
    number = int(index.frames.frame.max()) + 1  # one frame more than the sequence has
    name = f"{sequence}_{number:04d}.png"
    (root / "depth" / name).symlink_to(secret)
    problems = [p for p in index_database(root).problems if p.kind == "outside-root"]
    assert [p.path for p in problems] == [f"depth/{name}"]
    with serving(root, checkpoints) as server:
        assert server.frames.frame_file("depth", sequence, number) is None
        status, body = fetch(server, f"/frame/depth/{sequence}/{number}.png")
        assert status == 404 and SECRET not in body


def test_reading_a_link_out_of_the_root_names_the_file_and_where_it_leads(tmp_path, secret):
    root = tmp_path / "db"
    root.mkdir()
    (root / "inside.png").write_bytes(b"frame")
    (root / "out.png").symlink_to(secret)
    assert read_confined(root, root / "inside.png") == b"frame"
    with pytest.raises(FileNotFoundError, match=f"out.png: leads to {secret}, outside"):
        read_confined(root, root / "out.png")
