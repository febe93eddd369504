"""The ``upathfinder`` command. Each subcommand lives in its own module exposing ``register(subparsers)``."""

from __future__ import annotations

import argparse
import importlib
import sys

from upathfinder.errors import UPathError

__all__ = ["main", "build_parser"]

# Module names under upathfinder.cli; each adds its parser(s) and sets ``func``. Imports here must stay cheap
# (no torch, no matplotlib) so that ``upathfinder --help`` is instant.
COMMANDS = ["plan", "scen", "suite", "maps", "train", "eval", "report", "demo", "export"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="upathfinder", description="Grid pathfinding with a learned, universal heuristic (UPath).")
    parser.add_argument("--version", action="version", version="upathfinder 0.1.0")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in COMMANDS:
        try:
            module = importlib.import_module(f"upathfinder.cli.{name}")
        except ModuleNotFoundError as e:
            if e.name == f"upathfinder.cli.{name}":
                continue
            raise
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except UPathError as e:
        print(f"upathfinder: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("upathfinder: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
