"""Progress on stderr for the long commands: counted bars (frames, sequences, images) and a
ticking elapsed time for work done in one compiled call (a solve, a sweep's groups).

Both end their line with a newline once shown, so a log file (stderr redirected) reads one
line per bar. A bar whose first item includes compiling (``first_compiles``) says
``compiling`` until that item is done, and its rate and time left count from there: a first
item that takes the compile time would otherwise give an estimate hundreds of times too long.
"""
from __future__ import annotations

import contextlib
import sys
import threading
import time

DELAY = 0.5  # seconds before a bar appears: quick work (and a quick error) shows none


def bar(iterable, *, total=None, desc: str = "", unit: str, first_compiles: bool = False):
    """A tqdm bar on stderr over ``iterable`` counting ``unit`` (``total`` as given, else
    ``len(iterable)`` when it has one), shown after :data:`DELAY`. It stays on screen when
    done, so the last count shows.

    With ``first_compiles`` the bar reads ``<desc>: compiling [elapsed]`` until the first item
    is done (the next one is asked for), then ``<desc> (compiled in S s)`` with the count, the
    rate and the time left measured from the end of the first item; it is an iterable and a
    context manager, as the plain bar is.
    """
    from tqdm import tqdm

    if total is None and hasattr(iterable, "__len__"):
        total = len(iterable)
    shown = tqdm(None if first_compiles else iterable, total=total, desc=desc, unit=unit,
                 file=sys.stderr, dynamic_ncols=True, delay=DELAY)
    if not first_compiles:
        return shown
    return _FirstCompiles(iterable, shown, desc)


_NONE = object()  # no first item


class _FirstCompiles:
    """The bar of :func:`bar` with ``first_compiles``: ``shown`` (a tqdm bar without an
    iterable) is updated by hand as the items of ``iterable`` are done."""

    def __init__(self, iterable, shown, desc):
        self._iterable, self._shown, self._desc = iterable, shown, desc
        self._plain_format = shown.bar_format
        shown.bar_format = "{desc} [{elapsed}]"
        shown.set_description_str(f"{desc}: compiling", refresh=False)

    def __iter__(self):
        shown, start = self._shown, time.perf_counter()
        items = iter(self._iterable)
        with _ticker(shown):  # the first item's elapsed time counts up while it compiles
            first = next(items, _NONE)
            if first is not _NONE:
                yield first
        if first is _NONE:
            shown.close()
            return
        compiled = time.perf_counter() - start
        shown.bar_format = self._plain_format
        shown.set_description_str(f"{self._desc} (compiled in {compiled:.0f} s)", refresh=False)
        shown.reset(total=shown.total)  # the clock restarts here
        shown.initial = shown.n = shown.last_print_n = 1  # and the rate counts from here
        shown.delay = 0  # reset() showed the line, so close() must end it with a newline
        shown.refresh()
        for item in items:
            yield item
            shown.update(1)
        shown.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self._shown.close()


@contextlib.contextmanager
def ticking(desc: str):
    """Show ``desc`` and the elapsed time on stderr, updated every second, while the body runs.

    Yields a callable ``stage(message)`` that replaces the shown description (for work whose
    only progress is its stage: compiling, then solving).
    """
    from tqdm import tqdm

    shown = tqdm(total=None, desc=desc, bar_format="{desc} [{elapsed}]", file=sys.stderr,
                 dynamic_ncols=True, delay=DELAY)

    def stage(message):
        shown.set_description_str(message, refresh=False)
        shown.update(0)

    try:
        with _ticker(shown):
            yield stage
    finally:
        shown.close()


@contextlib.contextmanager
def _ticker(shown):
    """Redraw the tqdm bar ``shown`` every second while the body runs (its elapsed time counts
    up with no item done). ``update(0)``, not ``refresh()``: it waits for the bar's delay and
    records that the line was shown, so ``close()`` ends the line with a newline."""
    stop = threading.Event()

    def tick():
        while not stop.wait(1.0):
            shown.update(0)

    thread = threading.Thread(target=tick, daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join()
