"""Progress on stderr for the long commands: counted bars (frames, sequences, images) and a
ticking elapsed time for work done in one compiled call (a solve, a sweep's groups)."""
from __future__ import annotations

import contextlib
import sys
import threading

DELAY = 0.5  # seconds before a bar appears: quick work (and a quick error) shows none


def bar(iterable, *, total=None, desc: str = "", unit: str):
    """A tqdm bar on stderr over ``iterable`` counting ``unit`` (``total`` as given, else
    ``len(iterable)`` when it has one), shown after :data:`DELAY`. It stays on screen when
    done, so the last count shows."""
    from tqdm import tqdm

    return tqdm(iterable, total=total, desc=desc, unit=unit, file=sys.stderr, dynamic_ncols=True,
                delay=DELAY)


@contextlib.contextmanager
def ticking(desc: str):
    """Show ``desc`` and the elapsed time on stderr, updated every second, while the body runs.

    Yields a callable ``stage(message)`` that replaces the shown description (for work whose
    only progress is its stage: compiling, then solving).
    """
    from tqdm import tqdm

    shown = tqdm(total=None, desc=desc, bar_format="{desc} [{elapsed}]", file=sys.stderr,
                 dynamic_ncols=True, delay=DELAY)
    stop = threading.Event()

    def tick():
        while not stop.wait(1.0):
            shown.refresh()

    ticker = threading.Thread(target=tick, daemon=True)
    ticker.start()
    try:
        yield lambda message: shown.set_description_str(message)
    finally:
        stop.set()
        ticker.join()
        shown.close()
