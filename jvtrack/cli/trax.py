"""``jvtrack trax``: the TraX server the VOT toolkit starts (:mod:`jvtrack.integrations.trax`).

stdout carries the protocol, so everything else goes to stderr. A ``trackers.ini`` stanza for
the VOT toolkit::

    [jvtrack_vote]
    label = jvtrack-vote
    protocol = trax
    command = jvtrack trax --method vote
"""
from __future__ import annotations

import sys

from jvtrack.cli import tracking


def register(subparsers) -> None:
    """Add ``trax`` to an argparse subparsers object."""
    p = subparsers.add_parser(
        "trax", help="serve a tracker over TraX (the VOT toolkit's protocol)",
        description="Serve the tracker over the TraX protocol on stdin/stdout, as the VOT "
                    "toolkit starts it (protocol = trax in trackers.ini): rectangle regions, "
                    "image-path frames, 0-based boxes as VOT's. Needs vot-trax (pip install "
                    "'jvtrack[vot]').")
    tracking.add_method(p)
    p.set_defaults(func=run_trax)


def run_trax(args) -> int:
    """Handler of ``trax``."""
    try:
        from jvtrack.integrations import trax
    except ImportError as err:
        raise ValueError(str(err)) from None
    options = tracking.tracker_options(args)
    frames = trax.serve(**options)
    print(f"jvtrack trax: client quit after {frames} frames", file=sys.stderr)
    return 0
