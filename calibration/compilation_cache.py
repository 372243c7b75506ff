"""jax's persistent compilation cache in a user cache folder, for the CLI and notebooks.

A compiled bundle adjustment or calibration is stored on disk after its first compile; a later
process with the same shapes and options loads it instead of compiling again (the CLI's
``jvtrack ba`` and ``jvtrack calibrate`` pay the compile once per machine). In a notebook::

    from jvtrack.calibration.compilation_cache import enable_compilation_cache
    enable_compilation_cache()  # before the first jitted call

The folder: the ``directory`` argument, else ``$JVTRACK_CACHE_DIR``, else
``$XDG_CACHE_HOME/jvtrack/jax`` (``~/.cache/jvtrack/jax``). Entries are keyed by jax on the
program, the jax/jaxlib versions and the device, so a stale entry is never used; delete the
folder to reclaim the space.
"""
from __future__ import annotations

import os
from pathlib import Path

import jax


def cache_directory() -> Path:
    """The default cache folder (see the module docstring); not created."""
    if os.environ.get("JVTRACK_CACHE_DIR"):
        return Path(os.environ["JVTRACK_CACHE_DIR"]).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base).expanduser() / "jvtrack" / "jax"


def enable_compilation_cache(*, directory=None, min_compile_seconds=0.5) -> Path:
    """Switch on jax's persistent compilation cache for this process.

    Args:
      directory: folder for the cache (str or Path), or None for ``cache_directory()``.
      min_compile_seconds: only programs that took at least this long to compile are stored.
    Returns:
      The folder (created if missing).
    Raises:
      OSError when the folder cannot be created.
    """
    folder = Path(directory).expanduser() if directory is not None else cache_directory()
    folder.mkdir(parents=True, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", str(folder))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", float(min_compile_seconds))
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    return folder
