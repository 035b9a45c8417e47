"""Publication figures of a database with its networks and of imported maps."""

import cv2
from authors_files import write_published_map

from garnet_viz.cli import main


def check_figures(folder, names):
    for name in names:
        svg, png = folder / f"{name}.svg", folder / f"{name}.png"
        assert svg.read_text().lstrip().startswith(("<?xml", "<svg")), name
        image = cv2.imread(str(png))
        assert image is not None and image.shape[0] > 100 and image.std() > 10, name


def test_figures_of_a_database_with_its_networks(trained, tmp_path, capsys):
    root, checkpoints = trained
    out = tmp_path / "figures"
    args = ["figures", str(root), "--checkpoints", str(checkpoints), "--out", str(out)]
    assert main(args) == 0
    check_figures(out, ["shape_folds", "shape_fold1", "shape_fold2", "weight_folds"])
    votes = sorted(p.stem for p in out.glob("*_votes.svg"))
    assert votes == ["jeans_1_video_01_shape_votes", "jeans_1_video_01_weight_votes"]
    svg = (out / "shape_folds.svg").read_text()
    assert all(name in svg for name in ("jeans", "towels", "t-shirts"))  # the legend's text
    first = (out / "shape_folds.svg").read_bytes()
    assert main(args) == 0
    assert (out / "shape_folds.svg").read_bytes() == first  # no date, no random ids


def test_figures_of_imported_maps(tmp_path):
    files = [write_published_map(tmp_path / f"embeddings_no_0{k}.csv", k) for k in (1, 2)]
    maps = tmp_path / "maps"
    assert main(["import-map", *map(str, files), "--out", str(maps)]) == 0
    out = tmp_path / "figures"
    assert main(["figures", str(maps), "--out", str(out), "--sequence", "towels_3_video_02"]) == 0
    check_figures(out, ["published_shape_folds", "published_shape_fold1", "published_shape_fold2"])
    check_figures(out, ["published_towels_3_video_02_votes"])
