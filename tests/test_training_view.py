"""Watching GarNet learn: ``train --save`` writes each epoch's map, loss and validation
accuracy on an ``epoch`` timeline, and the weights trained are the same without it."""

import hashlib

import rerun as rr
import torch
from fake_database import make_fake_database
from processes import lines_until, rest_of_output, started

from garnet_viz.cli import main

TINY = ["--epochs", "2", "--set", "steps_per_epoch=2", "--set", "batch=4", "--set", "input_size=32"]


def weights_digest(path) -> str:
    state = torch.load(path, weights_only=True)["state_dict"]
    digest = hashlib.sha256()
    for name in sorted(state):
        digest.update(name.encode())
        digest.update(state[name].numpy().tobytes())
    return digest.hexdigest()


def test_train_save_logs_every_epoch_and_trains_the_same_weights(tmp_path):
    root = make_fake_database(
        tmp_path / "db", shapes=("jeans", "towels", "t-shirts"), garments=2, videos=3, frames=24
    )
    train = ["train", str(root), "--task", "shape", "--fold", "1", *TINY]
    rrd = tmp_path / "training.rrd"
    assert main([*train, "--out", str(tmp_path / "watched"), "--save", str(rrd)]) == 0
    assert main([*train, "--out", str(tmp_path / "plain")]) == 0
    name = "shape_fold1_cpu_depth.pt"
    assert weights_digest(tmp_path / "watched" / name) == weights_digest(tmp_path / "plain" / name)

    recording = rr.chunk.RrdReader(rrd).stream().collect()
    by_epoch = recording.reader(index="epoch").to_pandas()
    base = "/training/shape/fold1"
    points = by_epoch[f"{base}/map/validation:Points2D:positions"].dropna()
    assert by_epoch.loc[points.index, "epoch"].tolist() == [1, 2]
    assert all(len(p) > 0 for p in points)
    assert by_epoch[f"{base}/map/training_sample:Points2D:positions"].dropna().size == 2
    assert by_epoch[f"{base}/val_triplet_accuracy:Scalars:scalars"].dropna().size == 2
    by_step = recording.reader(index="step").to_pandas()
    losses = by_step[f"{base}/loss:Scalars:scalars"].dropna()
    assert by_step.loc[losses.index, "step"].tolist() == [0, 1, 2, 3]  # 2 epochs x 2 steps


def test_two_train_processes_on_one_folder_train_each_network_once(tmp_path):
    import sys
    import threading

    from garnet_viz.data.atomic import file_lock

    root = make_fake_database(
        tmp_path / "db", shapes=("jeans", "towels", "t-shirts"), garments=2, videos=3, frames=24
    )
    out = tmp_path / "shared"
    command = [sys.executable, "-m", "garnet_viz.cli", "train", str(root), "--task", "shape"]
    command += ["--fold", "1,2", *TINY, "--out", str(out)]
    outputs = [[], []]
    both_wait = threading.Barrier(3)

    def run(k: int) -> None:
        with started(command) as job:
            waiting = lines_until(job, lambda line: line.startswith("waiting for shape_fold1"), 300)
            outputs[k] += waiting
            both_wait.wait(timeout=300)
            outputs[k] += rest_of_output(job, 600)
            outputs[k].append(f"rc {job.wait(timeout=60)}")

    with file_lock(out / "shape_fold1_cpu_depth.pt.lock"):  # both start, and both wait
        threads = [threading.Thread(target=run, args=(k,)) for k in (0, 1)]
        for thread in threads:
            thread.start()
        both_wait.wait(timeout=300)
    for thread in threads:
        thread.join(timeout=600)
    text = ["".join(o) for o in outputs]
    assert all(t.endswith("rc 0") for t in text), text
    for fold in (1, 2):
        trained = sum(t.count(f"shape fold {fold} epoch 2/2:") for t in text)
        assert trained == 1, text  # one process trained it, the other kept it
    assert sum(t.count("another process trained it") for t in text) == 2
    names = sorted(p.name for p in out.iterdir() if p.is_file())
    assert names == [
        "shape_fold1_cpu_depth.pt",
        "shape_fold1_cpu_depth.pt.lock",
        "shape_fold2_cpu_depth.pt",
        "shape_fold2_cpu_depth.pt.lock",
    ]  # no partial checkpoint, no temporary file left


def test_the_database_shows_each_capture_as_it_is_written(tmp_path):
    from garnet_viz.data.synth.database import SynthConfig, synthesise_database
    from garnet_viz.pipeline.training_view import BuildRecorder
    from garnet_viz.viz.simulation import INFO, PROGRESS, STRIP
    from garnet_viz.viz.sinks import Sink

    rrd, root = tmp_path / "building.rrd", tmp_path / "sim"
    recorder = BuildRecorder(Sink("save", rrd), root)
    seen = []

    def shown(capture):
        recorder.capture(capture)
        seen.append((capture.done, capture.garment.id, capture.video))

    config = SynthConfig(garments_per_shape=2, captures=1, frames=6, size=(32, 24))
    synthesise_database(root, config, workers=1, progress=False, on_capture=shown)
    recorder.close()
    assert [done for done, _, _ in seen] == list(range(1, 11))  # 5 shapes x 2 garments

    by_capture = rr.chunk.RrdReader(rrd).stream().collect().reader(index="capture").to_pandas()
    strips = by_capture[f"{STRIP}:EncodedImage:blob"].dropna()
    assert by_capture.loc[strips.index, "capture"].tolist() == list(range(1, 11))
    assert by_capture[f"{PROGRESS}:Scalars:scalars"].dropna().iloc[-1][0] == 100.0
    texts = by_capture[f"{INFO}:TextDocument:text"].dropna()
    assert "SIMULATED" in str(texts.iloc[0]) and "g, weight bin" in str(texts.iloc[0])
