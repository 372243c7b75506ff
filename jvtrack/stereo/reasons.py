"""Reason codes of a stereo frame: why a pair was not tracked (0 when it was).

The jitted pipeline returns the int code; traj.csv and the pose stream carry its name.
"""

OK = 0  # three LEDs found, matched and triangulated
MISSING = 1  # fewer than three LEDs left after matching and post-processing
AMBIGUOUS = 2  # more than one candidate left for some color after post-processing
DEGENERATE = 3  # the three LEDs are (nearly) collinear: the normal T of (7.5) is undefined
GEOMETRY = 4  # the LED triangle's sides differ from the holder's: a wrong match

NAMES = ("ok", "missing", "ambiguous", "degenerate", "geometry")


def name(code) -> str:
    """Reason name for an int code (any integer-like); 'unknown' outside the table."""
    code = int(code)
    return NAMES[code] if 0 <= code < len(NAMES) else "unknown"
