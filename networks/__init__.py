"""Flax models and weight loading (installed as ``jvtrack.networks``)."""
