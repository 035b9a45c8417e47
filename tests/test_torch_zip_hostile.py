"""A damaged or hostile model file can do nothing to ``import-model`` but be refused in one
line naming it (exit 2): no crash, no traceback, no memory past a quarter GB more than
refusing a kilobyte that is not a zip, whatever its size. Each file is built here; the
processes that could crash or grow run on their own, under an address-space limit."""

import collections
import json
import os
import resource
import struct
import subprocess
import sys
import zipfile
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
import torch
from authors_files import authors_state
from test_authors_hostile import Call, Storage, claim_file, refusal, tensor_call, write_zip

TESTS = Path(__file__).resolve().parent
ADDRESS_SPACE = 3 << 30  # torch takes about 1.2 GB of address space when imported
EXTRA_PEAK_KB = 256 << 10  # what refusing a hostile file may hold beyond refusing 1 KB
CHILD = """
import resource, sys
from garnet_viz.cli import main
code = main(sys.argv[1:])
print("peak_rss_kb", resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
sys.exit(code)
"""


def limited() -> None:
    """The child's address space limited (preexec_fn): a memory bomb fails, not the host."""
    resource.setrlimit(resource.RLIMIT_AS, (ADDRESS_SPACE, ADDRESS_SPACE))


def child_env() -> dict[str, str]:
    """This checkout importable in a child, its torch on one thread (the host shares cores)."""
    path = os.pathsep.join([str(TESTS.parent), os.environ.get("PYTHONPATH", "")])
    return {**os.environ, "PYTHONPATH": path, "OMP_NUM_THREADS": "1"}


def import_alone(path: Path, out: Path, timeout: float = 120) -> tuple[int, str, int]:
    """``import-model PATH`` in a process of its own: exit status, stderr, peak RSS (kB)."""
    args = ["import-model", str(path), "--task", "shape", "--fold", "1", "--out", str(out)]
    done = subprocess.run(
        [sys.executable, "-c", CHILD, *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        preexec_fn=limited,
        env=child_env(),
    )
    peak = [int(line.split()[1]) for line in done.stdout.splitlines() if line.startswith("peak")]
    return done.returncode, done.stderr, peak[0] if peak else -1


def assert_refused_alone(path: Path, tmp_path: Path) -> tuple[str, int]:
    """The file refused by a process of its own in one line naming it, nothing written;
    (the line, the process's peak RSS in kB)."""
    out = tmp_path / "ck"
    code, error, peak = import_alone(path, out)
    assert code == 2, (code, error[-2000:])
    assert error.count("\n") == 1 and str(path) in error and "Traceback" not in error, error
    assert not out.exists()
    return error, peak


def nested_key_pickle(depth: int) -> bytes:
    """``{((...((),)...),): 1}``: a dict keyed by a tuple nested ``depth`` deep."""
    return b"\x80\x02})" + b"\x85" * depth + b"K\x01s."


def central_directory_bomb(path: Path, entries: int) -> Path:
    """A ZIP64 file of ``entries`` directory entries (one-letter names, no data) and the
    end records that count them: 47 bytes an entry."""
    fields = (20, 3, 20, 0, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0)
    row = struct.pack(zipfile.structCentralDir, zipfile.stringCentralDir, *fields) + b"x"
    with path.open("wb") as handle:
        for start in range(0, entries, 100_000):
            handle.write(row * min(100_000, entries - start))
        size = handle.tell()
        handle.write(
            struct.pack(
                zipfile.structEndArchive64,
                *(zipfile.stringEndArchive64, 44, 45, 45, 0, 0, entries, entries, size, 0),
            )
        )
        locator = (zipfile.stringEndArchive64Locator, 0, size, 1)
        handle.write(struct.pack(zipfile.structEndArchive64Locator, *locator))
        end = (zipfile.stringEndArchive, 0, 0, 0xFFFF, 0xFFFF, 0xFFFFFFFF, 0xFFFFFFFF, 0)
        handle.write(struct.pack(zipfile.structEndArchive, *end))
    return path


def set_extract_version(path: Path, version: int) -> Path:
    """The zip's first directory entry made to need ``version`` (63: zip 6.3) to extract."""
    data = bytearray(path.read_bytes())
    entry = data.index(zipfile.stringCentralDir)
    struct.pack_into("<H", data, entry + 6, version)
    path.write_bytes(bytes(data))
    return path


def test_a_dict_keyed_by_a_tuple_nested_a_million_deep_is_refused_not_a_crash(tmp_path):
    path = write_zip(tmp_path / "no_01.pth", nested_key_pickle(1_000_000))
    assert path.stat().st_size < 1_100_000
    error, _ = assert_refused_alone(path, tmp_path)
    assert "refused, nothing was loaded" in error


def test_a_tuple_key_nested_past_the_limit_is_refused_by_its_depth(tmp_path, capsys):
    path = write_zip(tmp_path / "no_01.pth", nested_key_pickle(1_000))
    error = refusal(capsys, path, tmp_path)
    assert "nests containers 100 deep or more" in error


def test_a_value_nested_past_the_limit_is_refused_by_its_depth(tmp_path, capsys):
    nested_list = b"\x80\x02}K\x01" + b"]" * 500 + b"a" * 499 + b"s."
    path = write_zip(tmp_path / "no_01.pth", nested_list)
    assert "nests containers 100 deep or more" in refusal(capsys, path, tmp_path)


def test_a_zip_entry_of_a_newer_zip_version_is_refused_in_one_line(tmp_path, capsys):
    path = set_extract_version(claim_file(tmp_path / "no_01.pth", {}), 64)
    error = refusal(capsys, path, tmp_path)
    assert "not a torch zip file" in error and "zip file version 6.4" in error


@pytest.mark.parametrize("stride", [2**63, 2**64, 2**70], ids=["2^63", "2^64", "2^70"])
def test_a_stride_beyond_int64_on_a_dimension_of_size_1_is_refused(tmp_path, capsys, stride):
    tensor = tensor_call(Storage("0", 4), (1, 4), (stride, 1))
    state = {"embedding_net.fc.0.weight": tensor}
    path = claim_file(tmp_path / "no_01.pth", state, {"0": bytes(16)})
    error = refusal(capsys, path, tmp_path)
    assert f"a tensor's stride is ({stride}, 1)" in error


def test_an_offset_past_the_storage_of_an_empty_tensor_is_refused(tmp_path, capsys):
    args = (Storage("0", 4), 2**64, (0,), (1,), False, collections.OrderedDict())
    tensor = Call(torch._utils._rebuild_tensor_v2, args)
    path = claim_file(tmp_path / "no_01.pth", {"a": tensor}, {"0": bytes(16)})
    assert f"offset {2**64}" in refusal(capsys, path, tmp_path)


def not_a_zip(path: Path) -> Path:
    path.write_bytes(b"not a zip " * 103)  # about 1 KB
    return path


def sets_pickle(path: Path) -> Path:
    """A pickle of 8 MB of empty sets (1.7 GB of objects if unpickled), deflated to 8 kB."""
    pickled = b"\x80\x02" + b"\x8f" * ((8 << 20) - 3) + b"."  # MAX_PICKLE_BYTES in all
    write_zip(path, pickled, method=zipfile.ZIP_DEFLATED)
    return path


def nan_at_the_end_of_the_largest_network(path: Path) -> Path:
    """The largest network accepted (a head for 512x512 frames) with that head in float64
    (270 MB) and a NaN in the last weight read: refused once every other weight is read."""
    state = authors_state(side=1)
    state["embedding_net.fc.0.weight"] = torch.full((256, 512 * 16 * 16), 0.01, dtype=torch.float64)
    last = state["embedding_net.fc.4.bias"] = state["embedding_net.fc.4.bias"].clone()
    last[-1] = float("nan")
    torch.save(state, path)
    return path


HOSTILE = {
    "7.6 million directory entries (357 MB)": lambda p: central_directory_bomb(p, 7_600_000),
    "2 million directory entries (94 MB)": lambda p: central_directory_bomb(p, 2_000_000),
    "a pickle of 8 MB of empty sets": sets_pickle,
    "a tuple key nested a million deep": lambda p: write_zip(p, nested_key_pickle(1_000_000)),
    "the largest network in float64 with a NaN": nan_at_the_end_of_the_largest_network,
}


@pytest.fixture(scope="module")
def refusing_1_kb(tmp_path_factory) -> int:
    """The peak RSS (kB) of a process that refuses 1 KB that is not a zip."""
    tmp_path = tmp_path_factory.mktemp("one_kb")
    error, peak = assert_refused_alone(not_a_zip(tmp_path / "no_01.pth"), tmp_path)
    assert "not a torch zip file" in error and peak > 0
    return peak


@pytest.mark.parametrize("build", HOSTILE.values(), ids=HOSTILE.keys())
def test_refusing_a_hostile_file_holds_at_most_256_mb_more_than_refusing_1_kb(
    tmp_path, refusing_1_kb, build
):
    path = build(tmp_path / "no_01.pth")
    _, peak = assert_refused_alone(path, tmp_path)
    path.unlink()
    print(f"peak RSS {peak} kB; refusing 1 KB: {refusing_1_kb} kB")
    assert 0 < peak <= refusing_1_kb + EXTRA_PEAK_KB, (peak, refusing_1_kb)


FUZZ_SEED = 59
MUTANTS = 300
WORKERS = 2


def fuzz_worker(base: Path, folder: Path, start: int, count: int) -> subprocess.CompletedProcess:
    """``count`` mutants from ``start`` imported one by one in a process of its own
    (``torch_zip_fuzz.py``), under the address-space limit, killed if it runs 5 minutes."""
    folder.mkdir()
    script = [str(TESTS / "torch_zip_fuzz.py"), str(base), str(folder)]
    return subprocess.run(
        [sys.executable, *script, str(FUZZ_SEED), str(start), str(count)],
        capture_output=True,
        text=True,
        timeout=300,
        preexec_fn=limited,
        env=child_env(),
    )


def test_three_hundred_mutants_of_a_real_checkpoint_are_each_imported_or_refused_in_one_line(
    tmp_path,
):
    base = tmp_path / "base.pth"
    torch.save(authors_state(side=1), base)  # GarNet's every tensor, 9 MB
    share = MUTANTS // WORKERS
    with ThreadPoolExecutor(WORKERS) as pool:
        runs = list(
            pool.map(
                lambda w: fuzz_worker(base, tmp_path / f"w{w}", w * share, share), range(WORKERS)
            )
        )
    for run in runs:  # a signal, a memory kill: the mutant it had started is named
        assert run.returncode == 0, (run.returncode, run.stderr[-1500:])
    rows = [json.loads(line) for run in runs for line in run.stdout.splitlines()]
    assert sorted(r["index"] for r in rows) == list(range(MUTANTS))
    wrong = [r for r in rows if r["outcome"] not in ("imported", "refused")]
    assert not wrong, wrong[:5]
    outcomes = Counter(r["outcome"] for r in rows)
    print(f"{MUTANTS} mutants of seed {FUZZ_SEED}: {dict(outcomes)}")
    assert outcomes["imported"] and outcomes["refused"]  # both ends were reached
