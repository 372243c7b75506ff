"""Tracker variants for the benchmarks' command lines: ``NAME:KEY=VALUE,...``.

KEY is a field of the tracker's static config (e.g. :class:`~jvtrack.trackers.vote.VoteConfig`)
or a name of its numeric params (e.g. ``VoteParams``); VALUE a number, or numbers joined by
``/`` for a tuple (``filter_scales=0.9/1/1.1``), or a word for a text field of the config
(``localizer=siamese``). ``NAME`` alone names one of a benchmark's preset variants. Used by
benchmarks/vote_scale.py (``--variant``) and benchmarks/robustness.py (``--vote``, ``--color``,
``--concept``).
"""
from __future__ import annotations

import argparse
import dataclasses

from jvtrack.trackers import Tracker


def parse(text: str, tracker: Tracker, presets: dict[str, dict] | None = None
          ) -> tuple[str, dict]:
    """``NAME:KEY=VALUE,...`` -> (NAME, {KEY: value}), the keys checked against ``tracker``'s
    config fields and params names; ``NAME`` alone is looked up in ``presets``."""
    name, _, body = text.partition(":")
    if not body:
        if name not in (presets or {}):
            raise argparse.ArgumentTypeError(
                f"unknown {tracker.name} variant {name!r} (known: {list(presets or {})}; or "
                f"NAME:KEY=VALUE,...)")
        return name, presets[name]
    pairs = [item.split("=") for item in body.split(",")]
    if any(len(p) != 2 for p in pairs):
        raise argparse.ArgumentTypeError(f"{text!r}: want NAME:KEY=VALUE,...")
    config_type = type(tracker.default_config)
    params_type = type(tracker.default_params())
    known = {f.name for f in dataclasses.fields(config_type)} | set(params_type._fields)
    unknown = sorted({k for k, _ in pairs} - known)
    if unknown:
        raise argparse.ArgumentTypeError(
            f"{text!r}: {unknown} are neither {config_type.__name__} fields nor "
            f"{params_type.__name__} names")
    return name, {k: tuple(float(x) for x in v.split("/")) if "/" in v else _number_or_word(v)
                  for k, v in pairs}


def _number_or_word(text: str):
    try:
        return float(text)
    except ValueError:
        return text


def _field_type(field: dataclasses.Field, default) -> type:
    """The type a field's value is cast to: its default's, or ``int`` for an ``int | None``
    field whose default is None (``redetect_after``)."""
    if default is None and str(field.type).startswith("int"):
        return int
    return type(default)


def setup(overrides: dict, tracker: Tracker):
    """``tracker``'s (config, params) for a variant's overrides: the keys that are config fields
    go to its default config (cast to the field's bool or int, also an ``int | None``), the
    others to its default params."""
    base = tracker.default_config
    fields = {f.name: _field_type(f, getattr(base, f.name)) for f in dataclasses.fields(base)}
    config = dataclasses.replace(base, **{
        k: fields[k](v) if fields[k] in (bool, int) else v for k, v in overrides.items()
        if k in fields})
    params = tracker.default_params(**{k: v for k, v in overrides.items() if k not in fields})
    return config, params
