"""The ``jvtrack`` command line: the parser, built from one module per command group, and
:func:`main`.

Each module of :data:`GROUPS` has ``register(subparsers) -> None``, which adds its subcommands
with ``set_defaults(func=handler)``; ``handler(args) -> int`` is the exit status. A command with
subcommands (``calibrate``, ``stereo``) keeps the subcommand's name in ``args.<command>_command``.
A handler reports a user's mistake by raising ValueError or OSError (FileNotFoundError, ...)
with a one-line message in the command line's words (the options, not the Python API's
arguments); :func:`main` prints ``jvtrack <command> [<subcommand>]: error: <message>`` and
returns 2.
"""
from __future__ import annotations

import argparse
import re
import sys

import jvtrack
from jvtrack.cli import ba, calibrate, stereo_commands, tracking, train, trax

GROUPS = (tracking, trax, calibrate, ba, stereo_commands, train)

# Options whose value is a list of numbers that may start with "-" (--box -20,-20,30,30): before
# Python 3.13 argparse takes such a value for an option unless it is one plain number.
NUMBER_LIST_OPTIONS = ("--box",)
_DASH_NUMBER = re.compile(r"-[\d.]")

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
    OSError becomes one line ``jvtrack <command> [<subcommand>]: error: <message>`` on stderr
    and status 2.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(_join_number_lists(argv))
    name = command_name(args)
    try:
        return args.func(args)
    except (ValueError, OSError) as err:
        print(f"{name}: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{name}: interrupted", file=sys.stderr)
        return 130


def command_name(args) -> str:
    """``"jvtrack stereo track"``: the program, the command and its subcommand, if any."""
    sub = getattr(args, f"{args.command.replace('-', '_')}_command", None)
    return " ".join(["jvtrack", args.command] + ([sub] if sub else []))


def _join_number_lists(argv: list[str]) -> list[str]:
    """``["--box", "-20,-20,30,30"]`` -> ``["--box=-20,-20,30,30"]`` for
    :data:`NUMBER_LIST_OPTIONS`, so argparse reads the value instead of an unknown option."""
    out = []
    i = 0
    while i < len(argv):
        if argv[i] in NUMBER_LIST_OPTIONS and i + 1 < len(argv) and _DASH_NUMBER.match(argv[i + 1]):
            out.append(f"{argv[i]}={argv[i + 1]}")
            i += 2
        else:
            out.append(argv[i])
            i += 1
    return out


__all__ = ["GROUPS", "build_parser", "command_name", "main"]
