"""A database's summary for people (text) and machines (JSON), with every problem listed."""

from __future__ import annotations

from typing import Any

from garnet_viz.data.index import DatabaseIndex
from garnet_viz.data.labels import (
    GARMENTS_FILE,
    check_garments_against_index,
    read_garments_table,
)
from garnet_viz.data.problems import LabelError, Problem
from garnet_viz.data.synth.database import simulator_mismatch


def garments_table_problems(index: DatabaseIndex) -> list[Problem]:
    """Problems of ``garments.csv`` (a bad row, or rows and sequences that do not match)."""
    path = index.root / GARMENTS_FILE
    if not path.is_file():
        return []
    try:
        table = read_garments_table(path)
    except LabelError as err:
        return [Problem("garments-table", GARMENTS_FILE, str(err))]
    return check_garments_against_index(table, index.garments)


def index_report(index: DatabaseIndex) -> dict[str, Any]:
    """Sequences per shape and garment, frames, modalities, extras and problems."""
    seqs = index.sequences
    problems = index.problems + garments_table_problems(index)
    return {
        "root": str(index.root),
        "fingerprint": index.fingerprint,
        "n_sequences": int(len(seqs)),
        "n_garments": int(len(index.garments)),
        "n_frames": {m: int((index.frames.modality == m).sum()) for m in ("depth", "rgb")},
        "frame_sizes": sorted({f"{w}x{h}" for w, h in zip(seqs.width, seqs.height, strict=True)}),
        "bit_depths": sorted({int(b) for b in index.frames.bit_depth}),
        "sequences_per_shape": {k: int(v) for k, v in seqs.groupby("shape").size().items()},
        "sequences_per_garment": {k: int(v) for k, v in index.garments.n_sequences.items()},
        "extras": list(index.extras),
        "problems": [p.__dict__ for p in problems],
        "simulator_mismatch": simulator_mismatch(index.root),
    }


def format_report(report: dict[str, Any]) -> str:
    """The report as lines a person reads in a terminal."""
    lines = [
        f"database {report['root']} (fingerprint {report['fingerprint']})",
        f"  {report['n_sequences']} sequences of {report['n_garments']} garments; "
        f"frames: {report['n_frames']['depth']} depth, {report['n_frames']['rgb']} rgb; "
        f"sizes {', '.join(report['frame_sizes'])}; bits {report['bit_depths']}",
        "  sequences per shape: "
        + ", ".join(f"{k} {v}" for k, v in report["sequences_per_shape"].items()),
        "  sequences per garment: "
        + ", ".join(f"{k} {v}" for k, v in report["sequences_per_garment"].items()),
    ]
    if report["extras"]:
        lines.append(f"  {len(report['extras'])} unlabelled extra frame(s) (robot_laundry_*)")
    if report.get("simulator_mismatch"):
        lines.append(f"  note: {report['simulator_mismatch']}")
    problems = report["problems"]
    lines.append(f"  {len(problems)} problem(s)" + (":" if problems else ""))
    lines += [f"    {p['kind']}: {p['path']}: {p['detail']}" for p in problems]
    return "\n".join(lines)
