"""The ``gama`` command line: all of the package's argparse lives in this package, one module per sub-command
(each defines ``register(subparsers)``, which adds its parser and sets ``func`` to the handler); the work is
done by the library modules they call.

A mistake the user can fix (an unknown pair, a missing or damaged dataset or run, a bad number, an
unwritable output) prints one line naming it and the fix, on stderr, with exit status 2; Ctrl-C prints
what was kept and exits with 130. Anything else is a bug and shows its traceback.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from gama.errors import UnknownName, UsageError
from gama.rundir import CheckpointError

# Modules that contribute sub-commands, in the order `gama --help` lists them.
COMMAND_MODULES: tuple[str, ...] = (
    "gama.cli.envs",
    "gama.cli.data",
    "gama.cli.align",
    "gama.cli.table1",
    "gama.cli.maps",
    "gama.cli.problems",
    "gama.cli.dail",
)


class Parser(argparse.ArgumentParser):
    """argparse, with a usage error in one line (the sub-commands' usage runs to many lines)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="gama",
        description="Domain-adaptive imitation on continuous control pairs: environments, expert "
        "demonstrations, GAMA alignment, baselines and the paper's tables.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def _user_errors() -> tuple[type[BaseException], ...]:
    """The errors printed in one line. A library module's own error can only have been raised once the module was
    imported, so none is imported here: a mistake found before the work (an unknown name) costs no torch import."""
    errors: list[type[BaseException]] = [UsageError, UnknownName, CheckpointError, FileExistsError]
    for module, name in (("gama.run", "NonFiniteLossError"), ("gama.dataset_manifest", "DatasetError")):
        if module in sys.modules:
            errors.append(getattr(sys.modules[module], name))
    return tuple(errors)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    prog = " ".join(["gama", args.command, getattr(args, "data_command", None) or ""]).rstrip()
    try:
        return int(args.func(args) or 0)
    except BrokenPipeError:  # the reader left (`gama envs | head`): not an error of ours
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except KeyboardInterrupt:
        print(f"{prog}: interrupted; {getattr(args, 'interrupted', 'nothing was written')}", file=sys.stderr)
        return 130
    except _user_errors() as err:
        print(f"{prog}: error: {err.args[0] if isinstance(err, KeyError) and err.args else err}", file=sys.stderr)
        return 2
    except OSError as err:
        if err.filename is None:  # not about a path the user named: a bug
            raise
        print(f"{prog}: error: cannot use {err.filename}: {err.strerror or err}", file=sys.stderr)
        return 2
