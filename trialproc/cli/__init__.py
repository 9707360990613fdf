"""The ``trialproc`` command line.

Each sub-command lives in its own module of this package with ``NAME``,
``HELP``, ``register(parser)`` and ``run(args) -> int``; this module only
assembles them, configures logging and maps exceptions to exit codes
(2 for bad input, 1 for processing failure). Heavy imports stay inside the
``run`` functions so ``trialproc --help`` is instant.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import sys
from collections.abc import Sequence

from .. import __version__
from ..errors import InputError, TrialprocError

__all__ = ["main", "build_parser", "COMMANDS"]

#: sub-command modules, in the order ``--help`` lists them
COMMANDS = (
    "process",
    "inspect",
    "init",
    "calibrate",
    "report",
    "model",
    "synth",
    "com",
    "mii",
    "export",
    "campaign",
)


def _common(suppress: bool) -> argparse.ArgumentParser:
    """Options accepted before or after the sub-command (defaults only on the main parser)."""
    d = (lambda v: argparse.SUPPRESS) if suppress else (lambda v: v)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--debug", action="store_true", default=d(False), help="show the traceback of an error")
    common.add_argument("--log-level", default=d("WARNING"), choices=["DEBUG", "INFO", "WARNING", "ERROR"])
    common.add_argument("--quiet", action="store_true", default=d(False), help="no progress bars (for scripts)")
    common.add_argument("--jobs", type=int, default=d(None), help="worker processes (default: number of cores)")
    return common


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every available sub-command."""
    common = _common(suppress=True)
    parser = argparse.ArgumentParser(
        prog="trialproc",
        description="Sea-trial motion data, postural control model and validation report.",
        parents=[_common(suppress=False)],
    )
    parser.add_argument("--version", action="version", version=f"trialproc {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        try:
            mod = importlib.import_module(f"{__name__}.{name}")
        except ModuleNotFoundError as err:
            if err.name == f"{__name__}.{name}":
                continue  # sub-command not built yet
            raise
        p = sub.add_parser(mod.NAME, help=mod.HELP, description=mod.HELP, parents=[common])
        mod.register(p)
        _common_below(p, common)
        p.set_defaults(_run=mod.run)
    return parser


def _common_below(parser: argparse.ArgumentParser, common: argparse.ArgumentParser) -> None:
    """Give the sub-sub-commands (``model design``, ``model simulate``) the shared options too."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for child in action.choices.values():
                for opt in common._actions:
                    if not any(s in child._option_string_actions for s in opt.option_strings):
                        child._add_action(opt)
                _common_below(child, common)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "_run", None):
        parser.print_help(sys.stderr)
        return 2
    logging.basicConfig(level=getattr(logging, args.log_level), format="%(levelname)s %(name)s: %(message)s")
    try:
        code = int(args._run(args))
        sys.stdout.flush()  # a reader that left early shows up here, not while Python shuts down
        return code
    except TrialprocError as err:
        if args.debug:
            raise
        print(f"error: {err}", file=sys.stderr)
        return 2 if isinstance(err, InputError) else 1
    except KeyboardInterrupt:
        print("error: interrupted; outputs already written are intact", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader stopped early (`trialproc inspect --json FILE | head -1`): end quietly, as a pipe
        # writer killed by SIGPIPE would (128 + 13), and keep Python from complaining when it flushes stdout
        _silence_stdout()
        return 141


def _silence_stdout() -> None:
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError):  # stdout without a file descriptor (captured by a test)
        pass
