"""Hostile model files are refused by ``import-model`` with one line naming the file, before
they make the process hold more than the network they claim to be: each file is built here,
tiny, from random weights or hand-made pickles."""

import collections
import io
import pickle
import re
import struct
import tracemalloc
import zipfile

import pytest
import torch
from authors_files import authors_state
from torch import nn

from garnet_viz.cli import main
from garnet_viz.model.authors import authors_network
from garnet_viz.model.checkpoints import read_checkpoint


class Call:
    """Pickles as ``function(*args)`` (REDUCE), or with ``state`` as that then BUILD."""

    def __init__(self, function, args, state=None):
        self.function, self.args, self.state = function, args, state

    def __reduce__(self):
        if self.state is None:
            return self.function, self.args
        return self.function, self.args, self.state


class Storage:
    """A storage reference claiming ``elements`` floats in the zip record ``data/<key>``."""

    def __init__(self, key, elements):
        self.key, self.elements = key, elements


class ClaimPickler(pickle.Pickler):
    """torch.save's persistent ids, with whatever length a :class:`Storage` claims."""

    def persistent_id(self, obj):
        if isinstance(obj, Storage):
            return ("storage", torch.FloatStorage, obj.key, "cpu", obj.elements)
        return None


def tensor_call(storage, shape, stride, state=None):
    """torch.save's call that rebuilds a tensor, with any shape and stride."""
    args = (storage, 0, shape, stride, False, collections.OrderedDict())
    return Call(torch._utils._rebuild_tensor_v2, args, state)


def write_zip(path, pickled, records=(), method=zipfile.ZIP_STORED):
    """A zip in torch.save's layout: ``model/data.pkl`` and ``model/data/<key>`` records."""
    with zipfile.ZipFile(path, "w", method) as archive:
        archive.writestr("model/data.pkl", pickled)
        archive.writestr("model/byteorder", "little")
        for key, data in dict(records).items():
            archive.writestr(f"model/data/{key}", data)
    return path


def claim_file(path, obj, records=()):
    """A torch zip file whose pickle is ``obj`` pickled with :class:`ClaimPickler`."""
    buffer = io.BytesIO()
    ClaimPickler(buffer, protocol=2).dump(obj)
    return write_zip(path, buffer.getvalue(), records)


def refusal(capsys, path, tmp_path):
    """import-model's error for ``path``: one line naming the file, exit 2, nothing
    written, and none of torch's advice to load it blindly."""
    out = tmp_path / "ck"
    args = ["import-model", str(path), "--task", "shape", "--fold", "1", "--out", str(out)]
    assert main(args) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and str(path) in error, error
    assert "Traceback" not in error and "weights_only" not in error
    assert not out.exists()
    return error


def _newobj_with_arguments(path):
    """NEWOBJ of Linear with (65536, 65536), as no pickler writes it for a module."""
    size = struct.pack("<i", 65536)
    pickled = b"\x80\x02ctorch.nn.modules.linear\nLinear\nJ" + size + b"J" + size + b"\x86\x81."
    write_zip(path, pickled)


@pytest.mark.parametrize(
    "write, said",
    [
        (
            lambda path: torch.save({"model": Call(nn.Linear, (65536, 65536))}, path),
            "calls torch.nn.modules.linear.Linear(65536, 65536)",
        ),
        (
            lambda path: torch.save({"model": Call(nn.BatchNorm2d, (64,))}, path),
            "calls torch.nn.modules.batchnorm.BatchNorm2d(64,)",
        ),
        (_newobj_with_arguments, "makes torch.nn.modules.linear.Linear with arguments (65536,"),
    ],
    ids=["Linear(65536, 65536)", "BatchNorm2d(64)", "NEWOBJ with arguments"],
)
def test_a_layer_class_made_with_arguments_is_refused_before_it_is_made(
    tmp_path, capsys, write, said
):
    path = tmp_path / "no_01.pth"
    write(path)
    assert path.stat().st_size < 2048  # a kilobyte asking for 16 GiB
    error = refusal(capsys, path, tmp_path)
    assert said in error and "refused" in error


def test_a_stride_0_tensor_claiming_a_huge_head_is_refused_before_any_network_is_sized(
    tmp_path, capsys
):
    state = authors_state(side=1)
    state["embedding_net.fc.0.weight"] = torch.zeros(1).expand(256, 512 * 2048 * 2048)
    path = tmp_path / "no_01.pth"
    torch.save(state, path)
    error = refusal(capsys, path, tmp_path)
    assert f"a tensor of shape (256, {512 * 2048 * 2048}) (stride (0, 0))" in error
    assert re.search(r"over storage \d+ of 1$", error.strip()), error


def test_a_storage_claiming_more_elements_than_its_record_holds_is_refused_unread(tmp_path, capsys):
    storage = Storage("0", 1 << 40)
    state = {"embedding_net.fc.0.weight": tensor_call(storage, (1 << 20, 1 << 20), (1 << 20, 1))}
    path = claim_file(tmp_path / "no_01.pth", state, {"0": bytes(4)})
    error = refusal(capsys, path, tmp_path)
    assert f"storage 0 claims {1 << 40} elements" in error and "holds 4 bytes" in error


def test_a_tensor_reshaped_after_it_is_rebuilt_is_refused(tmp_path, capsys):
    storage = Storage("0", 1)
    small = tensor_call(storage, (1,), (1,))
    # BUILD of a tensor would call Tensor.__setstate__: set_ to any shape over the storage
    grown = tensor_call(storage, (1,), (1,), state=(small, 0, (1 << 30, 1 << 30), (0, 0)))
    path = claim_file(tmp_path / "no_01.pth", {"embedding_net.fc.0.weight": grown}, {"0": bytes(4)})
    assert "changes a TensorRecord after it is rebuilt" in refusal(capsys, path, tmp_path)


def test_a_zip_bomb_pickle_is_refused_from_the_zip_directory_without_inflating_it(tmp_path, capsys):
    path = tmp_path / "no_01.pth"
    inflated = 64 << 20
    with (
        zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as archive,
        archive.open("model/data.pkl", "w") as stream,
    ):
        for _ in range(inflated >> 20):
            stream.write(bytes(1 << 20))
    assert path.stat().st_size < inflated // 100
    tracemalloc.start()
    try:
        with pytest.raises(ValueError, match=f"inflates to {inflated} bytes"):
            authors_network(path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < inflated // 8, f"{peak} bytes held while refusing"
    assert "(its zip directory says)" in refusal(capsys, path, tmp_path)


def test_a_zip_directory_claiming_gigabytes_is_refused_before_reading(tmp_path, capsys):
    path = claim_file(tmp_path / "no_01.pth", {}, {"0": bytes(4)})
    data = bytearray(path.read_bytes())
    entry = data.index(b"PK\x01\x02")  # the zip directory's entries, to model/data/0's
    while not data[entry + 46 :].startswith(b"model/data/0"):
        entry = data.index(b"PK\x01\x02", entry + 4)
    struct.pack_into("<I", data, entry + 24, 0xFFFFFFF0)  # its size inflated: 4 GiB
    path.write_bytes(bytes(data))
    assert "its zip entries inflate to" in refusal(capsys, path, tmp_path)


def test_a_pickle_that_sizes_its_memo_past_its_length_is_refused(tmp_path, capsys):
    memo_bomb = b"\x80\x02N" + b"r" + struct.pack("<I", 1 << 24) + b"."
    path = write_zip(tmp_path / "no_01.pth", memo_bomb)
    assert f"memo entry {1 << 24}" in refusal(capsys, path, tmp_path)


def test_a_file_not_in_torch_zip_format_is_refused_in_one_line(tmp_path, capsys):
    path = tmp_path / "no_01.pth"
    path.write_bytes(pickle.dumps({"embedding_net.fc.0.weight": [0.0]}))
    assert "not a torch zip file" in refusal(capsys, path, tmp_path)


def _spoil(value, index=5):
    def spoil(state, name):
        state[name] = state[name].clone()
        state[name].view(-1)[index] = value

    return spoil


def _as_float64(value):
    def spoil(state, name):
        state[name] = state[name].double()
        state[name].view(-1)[0] = value

    return spoil


@pytest.mark.parametrize(
    "name, spoil, said",
    [
        ("embedding_net.fc.2.weight", _spoil(float("nan")), "1 of 65536 values that are not"),
        ("embedding_net.features.4.0.conv1.weight", _spoil(float("inf")), "not finite"),
        ("embedding_net.fc.0.bias", _as_float64(1e300), "not finite numbers (NaN or infinity, in"),
        ("embedding_net.features.5.1.bn2.running_var", _spoil(-0.5), "negative variances"),
    ],
    ids=["NaN", "inf", "too large for float32", "negative running_var"],
)
def test_weights_that_are_not_numbers_are_refused_by_the_parameters_name(
    tmp_path, capsys, name, spoil, said
):
    state = authors_state(side=1)
    spoil(state, name)
    path = tmp_path / "no_01.pth"
    torch.save(state, path)
    error = refusal(capsys, path, tmp_path)
    assert f"refused: {name} holds" in error and said in error


def test_a_head_made_for_another_input_size_imports_reported_as_that_size(tmp_path, capsys):
    state = authors_state(side=4)
    path = tmp_path / "no_01.pth"
    torch.save(state, path)
    out = tmp_path / "ck"
    args = ["import-model", str(path), "--task", "shape", "--fold", "1", "--out", str(out)]
    assert main(args) == 0
    assert "128x128 frames" in capsys.readouterr().out
    written = read_checkpoint(out / "shape_fold1_paper_depth.pt")
    assert written["meta"]["input_size"] == 128
    head = written["state_dict"]["head.1.weight"]
    assert torch.equal(head, state["embedding_net.fc.0.weight"])


def test_a_head_for_no_square_input_is_refused_naming_it(tmp_path, capsys):
    state = authors_state(side=1)
    state["embedding_net.fc.0.weight"] = torch.zeros(256, 512 * 3)
    path = tmp_path / "no_01.pth"
    torch.save(state, path)
    error = refusal(capsys, path, tmp_path)
    assert "embedding_net.fc.0.weight has shape (256, 1536)" in error and "512 x k x k" in error
