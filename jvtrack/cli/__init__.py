"""The ``jvtrack`` command line: the parser, built from one module per command group, and
:func:`main`.

Each module of :data:`GROUPS` has ``register(subparsers) -> None``, which adds its subcommands
with ``set_defaults(func=handler)``; ``handler(args) -> int`` is the exit status. A handler
reports a user's mistake by raising ValueError or OSError (FileNotFoundError, ...) with a
one-line message; :func:`main` prints ``jvtrack <command>: error: <message>`` and returns 2.
"""
from __future__ import annotations

import argparse
import sys

import jvtrack
from jvtrack.cli import ba, calibrate, stereo, tracking

GROUPS = (tracking, calibrate, ba, stereo)

DESCRIPTION = (
    "jvtrack: visual object tracking and stereo 3D tracking in pure, jit-compiled JAX.\n\n"
    "`jvtrack COMMAND --help` explains each command."
)


def build_parser() -> argparse.ArgumentParser:
    """The ``jvtrack`` parser with every command of :data:`GROUPS`."""
    parser = argparse.ArgumentParser(prog="jvtrack", description=DESCRIPTION,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"jvtrack {jvtrack.__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for group in GROUPS:
        group.register(sub)
    return parser


def main(*, argv=None) -> int:
    """Run the command line on ``argv`` (default: ``sys.argv[1:]``); returns the exit status.

    argparse exits (status 2, with usage) on malformed arguments; a handler's ValueError or
    OSError becomes one line ``jvtrack <command>: error: <message>`` on stderr and status 2.
    """
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, OSError) as err:
        print(f"jvtrack {args.command}: error: {err}", file=sys.stderr)
        return 2


__all__ = ["GROUPS", "build_parser", "main"]
