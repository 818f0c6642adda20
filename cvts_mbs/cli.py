"""Command line: ``cvts-mbs <command> ...``, a thin layer over the library.

Each command lives in its own module, which provides ``register(subparsers)``; the parser it adds
sets ``func`` to a callable taking the parsed arguments. Bad input (`InputError`) prints one line
and exits with status 2; a failed or diverged run (`SolverError`) exits with status 3.
"""

import argparse
import importlib
import os
import sys

# The solvers' problems are small (per step, per frequency block): one BLAS thread is 5-10x faster than
# several on a 2-core machine. Set before numpy is loaded; the environment may override it.
for _variable in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OMP_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

from . import __version__  # noqa: E402
from .errors import InputError, SolverError

#: Modules that each register one sub-command.
COMMAND_MODULES = ("cvts_mbs.sdof", "cvts_mbs.modal.cli", "cvts_mbs.solvers.cli", "cvts_mbs.main_job",
                   "cvts_mbs.sweep")


class _Parser(argparse.ArgumentParser):
    """Usage errors as one line (no usage block), exit status 2, like `InputError`; sub-command parsers
    inherit the class."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser():
    parser = _Parser(prog="cvts-mbs", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"cvts-mbs {__version__}")
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in COMMAND_MODULES:
        importlib.import_module(module).register(subparsers)
    for command in _commands(parser):
        command.add_argument("--quiet", action="store_true", help="no progress lines or bars (on stderr)")
    return parser


def _commands(parser):
    """The parsers that run something: those without sub-commands (``modes rail``, not ``modes``)."""
    nested = [action for action in parser._actions if isinstance(action, argparse._SubParsersAction)]
    if not nested:
        yield parser
    for action in nested:
        for command in action.choices.values():
            yield from _commands(command)


def main(argv=None):
    """Entry point of the ``cvts-mbs`` console script; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        args.func(args)
    except InputError as exc:
        print(f"cvts-mbs: error: {exc}", file=sys.stderr)
        return 2
    except SolverError as exc:
        print(f"cvts-mbs: run failed: {exc}", file=sys.stderr)
        return 3
    return 0


if __name__ == "__main__":
    sys.exit(main())
