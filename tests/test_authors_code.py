"""``--authors-code`` decides as one of the authors' two published files does."""

import pytest

from garnet_viz.analysis.rules import DecisionRules
from garnet_viz.cli import build_parser
from garnet_viz.commands.args import rules_from_args


def rules_of(*argv: str) -> DecisionRules:
    return rules_from_args(build_parser().parse_args(["evaluate", "ROOT", *argv]))


def test_each_authors_file_sets_its_mode_level_stop_rule_and_grid():
    kcnet = rules_of("--authors-code", "kcnet")
    assert (kcnet.mode, kcnet.mass, kcnet.stop_rule, kcnet.grid) == (
        "paper",
        pytest.approx(0.94),
        "first",
        "authors-folds",
    )
    garnet = rules_of("--authors-code", "garnet")
    assert (garnet.mode, garnet.mass, garnet.stop_rule, garnet.grid) == (
        "paper",
        pytest.approx(0.95),
        "final",
        "authors",
    )


def test_without_it_the_options_decide_and_it_refuses_an_option_set_against_it():
    assert rules_of() == DecisionRules()
    assert rules_of("--mode", "paper", "--level", "94").mass == pytest.approx(0.94)
    with pytest.raises(ValueError, match="--authors-code kcnet sets --level 94.0, not 90.0"):
        rules_of("--authors-code", "kcnet", "--level", "90")
    with pytest.raises(ValueError, match="sets --paper-grid authors, not authors-folds"):
        rules_of("--authors-code", "garnet", "--paper-grid", "authors-folds")


@pytest.mark.parametrize("command", ["evaluate", "view", "workbench", "app"])
def test_the_commands_that_decide_take_it(command):
    argv = [command] + ([] if command == "app" else ["ROOT"]) + ["--authors-code", "kcnet"]
    argv += ["--all"] if command == "view" else []
    assert build_parser().parse_args(argv).authors_code == "kcnet"
