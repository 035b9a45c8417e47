"""Running one parsed command: the package's errors (``garnet_viz.errors``) become one clear
line and exit code 2; any other exception is a bug and keeps its traceback (exit code 1)."""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from types import ModuleType

from garnet_viz.commands.stopping import exit_status, stop_on_sigterm
from garnet_viz.errors import GarnetVizError, UsageError

ERRORS = (GarnetVizError,)


def run_parsed(args: argparse.Namespace, name: str, *, own_process: bool = False) -> int:
    """Run a parsed command, turning the library's errors into one clear line; a command
    with a ``kernels`` setting runs torch at that kernel level (``own_process``: this
    process was started for the command, and may start again to set it). SIGTERM stops
    it as Ctrl-C does: a server closes, and either signal ends other commands with one
    line and the shell's status for it."""
    try:
        if getattr(args, "kernels", "default") != "default":
            pin_kernels(args.kernels, own_process=own_process)
        with stop_on_sigterm():
            return int(args.run(args) or 0)
    except KeyboardInterrupt as stop:
        print(f"{name}: stopped ({stop or 'Ctrl-C'})", file=sys.stderr)
        return exit_status(stop)
    except ERRORS as err:
        return _report(name, err)
    except FileNotFoundError as err:
        if not names_missing_path(args, err):
            raise  # a file the package itself should have made or found: a bug
        return _report(name, err)


def _report(name: str, err: Exception) -> int:
    """Print ``err`` as the command's one line of error (a KeyError's message unquoted)."""
    message = err.args[0] if isinstance(err, KeyError) and err.args else err
    print(f"{name}: error: {message}", file=sys.stderr)
    return 2


def names_missing_path(args: argparse.Namespace, err: FileNotFoundError) -> bool:
    """Whether the file ``err`` misses is a path given on the command line, or lies in a
    folder given there: then it is the user's input that is wrong, not the package."""
    if err.filename is None:
        return False
    missing = Path(os.path.abspath(os.fsdecode(err.filename)))
    for value in vars(args).values():
        for item in value if isinstance(value, list | tuple) else (value,):
            if isinstance(item, str | os.PathLike):
                named = Path(os.path.abspath(os.fsdecode(item)))
                if missing == named or named in missing.parents:
                    return True
    return False


def pin_kernels(kernels: str, *, own_process: bool) -> None:
    """Make torch run its CPU kernels at ``kernels`` in this process. The level is set in
    the environment, which torch reads when it first runs a kernel: before torch is
    imported that is enough; after (a kernel may have run), a process of the command's
    own starts again with it set, and any other caller is refused. So is a CPU on which
    torch does not run at that level."""
    from garnet_viz.model.provenance import kernel_environment, kernel_level

    wanted = kernel_environment(kernels)
    if "torch" in sys.modules and any(os.environ.get(k) != v for k, v in wanted.items()):
        if not own_process:
            raise UsageError(
                f"kernels {kernels}: torch was imported in this process before the setting; "
                "run the command in a process of its own"
            )
        os.environ.update(wanted)
        sys.stdout.flush()
        sys.stderr.flush()
        os.execv(sys.executable, [sys.executable, *sys.orig_argv[1:]])
    os.environ.update(wanted)
    running = kernel_level()
    if running != kernels:
        raise UsageError(f"kernels {kernels}: torch runs at {running} on this CPU, not {kernels}")


def run_command(module: str | ModuleType, argv: Sequence[str] | None, prog: str) -> int:
    """One command on its own, under its own program name (``app.py``)."""
    if isinstance(module, str):
        module = sys.modules[module]
    parser = argparse.ArgumentParser(prog=prog, description=module.HELP)
    module.add_arguments(parser)
    parser.set_defaults(run=module.run)
    return run_parsed(parser.parse_args(argv), prog)
