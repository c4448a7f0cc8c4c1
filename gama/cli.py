"""The ``gama`` command line. Each sub-command lives in the module that does the work: the module
defines ``register(subparsers)``, which adds its parser and sets ``func`` to the handler."""

from __future__ import annotations

import argparse
import importlib
import sys

# Modules that contribute sub-commands, in the order `gama --help` lists them.
COMMAND_MODULES: tuple[str, ...] = ("gama.catalog", "gama.data_cli", "gama.train_cli", "gama.table1")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="gama",
        description="Domain-adaptive imitation on continuous control pairs: environments, expert "
        "demonstrations, GAMA alignment, baselines and the paper's tables.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
