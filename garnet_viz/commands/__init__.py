"""One module per subcommand of ``garnet-viz``: each has ``NAME``, ``HELP``,
``add_arguments(parser)`` and ``run(args) -> int``, and only parses, calls the library and
prints."""

from garnet_viz.commands import (
    annotate,
    app,
    bench,
    embed,
    evaluate,
    figures,
    folds,
    import_map,
    import_model,
    index,
    live,
    probe,
    relabel,
    synth,
    train,
    view,
    workbench,
)

COMMANDS = (
    index,
    synth,
    probe,
    train,
    embed,
    evaluate,
    view,
    folds,
    relabel,
    annotate,
    workbench,
    live,
    import_model,
    import_map,
    figures,
    bench,
    app,
)
