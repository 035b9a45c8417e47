"""Weight label sets, the garments table's validation, and leave-one-garment-out folds."""

import pytest
from fake_database import make_fake_database

from garnet_viz.data.folds import get_fold, make_folds, validation_fold
from garnet_viz.data.index import index_database
from garnet_viz.data.labels import (
    default_label_set,
    describe_bins,
    grams_label_set,
    paper_label_set,
    read_garments_table,
)
from garnet_viz.data.layout import SHAPES
from garnet_viz.data.problems import LabelError
from garnet_viz.data.report import garments_table_problems

IDS = [f"{s}_{g}" for s in SHAPES for g in range(1, 5)]


def test_paper_labels_follow_the_shape_category():
    labels = paper_label_set(IDS)
    assert labels.bin_of("towels_3") == "light"
    assert labels.bin_of("t-shirts_1") == "medium"
    assert labels.bin_of("sweaters_2") == "heavy"
    assert labels.label("shape", "t-shirts_4") == 4
    assert labels.label("weight", "jeans_1") == 2


def test_grams_labels_cut_at_thresholds():
    labels = grams_label_set({"towels_1": 174.9, "towels_2": 175, "jeans_1": 300}, (175, 300))
    assert labels.weight == {"towels_1": "light", "towels_2": "medium", "jeans_1": "heavy"}
    assert labels.fingerprint != paper_label_set(labels.weight).fingerprint
    with pytest.raises(LabelError, match="not increasing"):
        grams_label_set({"towels_1": 100}, (300, 175))


@pytest.mark.parametrize(
    "row, message",
    [
        ("hats,1,100,light", "line 3: unknown shape 'hats'"),
        ("jeans,1,250,heavy", "line 3: duplicate garment jeans_1"),
        ("towels,2,-5,light", "line 3: grams '-5' must be a positive number"),
        ("towels,2,abc,light", "line 3: grams 'abc' is not a number"),
        ("towels,2,90,huge", "line 3: weight bin 'huge' not in"),
    ],
)
def test_garments_table_bad_rows_name_the_row(tmp_path, row, message):
    path = tmp_path / "garments.csv"
    path.write_text(f"shape,garment,grams,weight_bin\njeans,1,250,heavy\n{row}\n")
    with pytest.raises(LabelError, match=message):
        read_garments_table(path)


def test_garments_table_against_sequences(tmp_path):
    make_fake_database(tmp_path, shapes=("jeans",), garments=2, videos=1, frames=2)
    (tmp_path / "garments.csv").write_text(
        "shape,garment,grams,weight_bin\njeans,1,250,heavy\njeans,3,240,heavy\n"
    )
    index = index_database(tmp_path)
    found = {(p.kind, p.path) for p in garments_table_problems(index)}
    assert found == {
        ("garment-no-sequences", "garments.csv jeans_3"),
        ("garment-no-row", "jeans_2"),
    }
    labels = default_label_set(tmp_path, index.garments.index)
    assert labels.source == "garments.csv" and labels.grams["jeans_1"] == 250


def test_where_the_bins_come_from_is_said_in_words(tmp_path):
    # a garments.csv whose bins are the default thresholds' says so; one that differs
    # from them, the authors' rule and grams at thresholds each say what they are
    path = tmp_path / "garments.csv"
    path.write_text("shape,garment,grams,weight_bin\njeans,1,310,heavy\ntowels,1,150,light\n")
    stated = default_label_set(tmp_path, [])
    assert describe_bins(stated) == (
        "as garments.csv states them (its weight_bin column), the same as grams at 175 g and 300 g"
    )
    path.write_text("shape,garment,grams,weight_bin\njeans,1,310,medium\ntowels,1,150,light\n")
    assert describe_bins(default_label_set(tmp_path, [])).endswith("(its weight_bin column)")
    assert describe_bins(paper_label_set(IDS)).startswith("the authors' rule")
    cut = grams_label_set({"jeans_1": 310}, (150, 250))
    assert describe_bins(cut) == "from grams: light below 150 g, heavy from 250 g"


def test_folds_leave_one_garment_out_per_shape():
    folds = make_folds(IDS)
    assert [f.number for f in folds] == [1, 2, 3, 4]
    tested = [g for f in folds for g in f.test]
    assert sorted(tested) == sorted(IDS)  # every garment tested exactly once
    for fold in folds:
        assert not set(fold.train) & set(fold.test)
        assert set(fold.train) | set(fold.test) == set(IDS)
        assert fold.test == tuple(sorted(f"{s}_{fold.number}" for s in SHAPES))
    assert get_fold(IDS, 3).test[0] == "jeans_3"
    with pytest.raises(ValueError, match="no fold 5"):
        get_fold(IDS, 5)


def test_validation_fold_holds_out_one_training_garment_per_class():
    fold = get_fold(IDS, 1)
    shape_of = {g: SHAPES.index(g.rsplit("_", 1)[0]) for g in IDS}
    inner = validation_fold(fold, shape_of)
    assert inner.test == tuple(sorted(f"{s}_4" for s in SHAPES))  # the last of each shape
    assert set(inner.train) | set(inner.test) == set(fold.train)
    assert not set(inner.train) & set(inner.test)
    assert not (set(inner.train) | set(inner.test)) & set(fold.test)  # test garments stay out
    # a class with one training garment keeps it: holding it out would remove the class
    weight_of = {g: 0 if g == "jeans_2" else 1 for g in IDS}
    inner = validation_fold(fold, weight_of)
    assert "jeans_2" in inner.train and len(inner.test) == 1
    with pytest.raises(ValueError, match="no class has two training garments"):
        validation_fold(get_fold(IDS[:8], 1), {g: i for i, g in enumerate(IDS)})
