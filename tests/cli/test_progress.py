"""Progress lines in a log (stderr redirected, as pytest captures it): each ends with a
newline, and a bar whose first item compiles says so and measures its rate after it."""
import re
import sys
import time

from jvtrack.cli import progress


def test_ticking_line_ends_with_a_newline(capsys, bars_at_once):
    with progress.ticking("solving") as stage:
        time.sleep(1.3)  # one tick
        stage("polishing")
    print("next line", flush=True, file=sys.stderr)
    err = capsys.readouterr().err
    assert "polishing [00:0" in err
    assert re.search(r"\[00:0\d\]\nnext line", err), repr(err)


def test_quick_ticking_shows_nothing(capsys):
    with progress.ticking("quick"):
        pass
    assert capsys.readouterr().err == ""


def slow_first(n, first_s, rest_s):
    for i in range(n):
        time.sleep(first_s if i == 0 else rest_s)
        yield i


def test_first_item_is_compiling_and_the_rate_counts_after_it(capsys, bars_at_once):
    items = []
    with progress.bar(slow_first(8, 1.5, 0.05), total=8, desc="tracking", unit="pair",
                      first_compiles=True) as pairs:
        for item in pairs:
            time.sleep(0.05)
            items.append(item)
    assert items == list(range(8))
    err = capsys.readouterr().err
    assert err.endswith("\n")
    assert err.index("tracking: compiling [00:0") < err.index("tracking (compiled in ")
    last = err.strip().split("\r")[-1]
    assert "8/8" in last
    # 7 items of 0.1 s after the first: ~10 pairs/s (the first item's 1.55 s would give ~4)
    rate = float(re.search(r"([\d.]+)pair/s", last)[1])
    assert 5.5 < rate < 12, last
