"""Glue to the benchmark toolkits, each in its own module and behind its optional extra.

- :mod:`jvtrack.integrations.got10k`: a ``got10k.trackers.Tracker`` for got10k's experiments
  (``pip install jvtrack[got10k]``).
- :mod:`jvtrack.integrations.trax`: a TraX server for the VOT toolkit (``pip install
  jvtrack[vot]``), run as ``jvtrack trax --method M``.

Importing this package imports neither toolkit.
"""
