"""Output paths of the command line, checked before any work starts.

A command that would fail only when it writes (an ``--out`` naming an existing file where a
folder is expected, a folder where a file is expected, an unwritable place, a ``--plot`` of a
type matplotlib cannot write) raises ValueError naming the option here, so the user loses no
work and nothing is left half-written.
"""
from __future__ import annotations

import os
from pathlib import Path


def _check_parent(path: Path, option: str) -> None:
    """The nearest existing ancestor of ``path`` must be a writable folder (missing folders
    between it and ``path`` are created when the output is written)."""
    parent = path.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise ValueError(f"{option} {path}: {parent} is a file, not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ValueError(f"{option} {path}: no permission to write in {parent}")


def check_folder(path, *, names=(), option: str = "--out") -> Path:
    """An output folder, checked before the work.

    Args:
      path: the folder the command writes into (created later if missing).
      names: file names the command will write in it.
      option: the command-line option that named ``path``, for the message.
    Returns:
      ``Path(path)``.
    Raises:
      ValueError: ``path`` is an existing file or cannot be created or written, or one of
        ``names`` is an existing folder in it.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ValueError(f"{option} {path}: is an existing file; {option} names the output folder")
    if path.is_dir():
        if not os.access(path, os.W_OK | os.X_OK):
            raise ValueError(f"{option} {path}: no permission to write in this folder")
    else:
        _check_parent(path, option)
    for name in names:
        if (path / name).is_dir():
            raise ValueError(f"{option} {path}: {path / name} is a folder, so the output file "
                             f"{name} cannot be written")
    return path


def check_file(path, *, option: str = "--out", suffixes=None) -> Path:
    """An output file, checked before the work.

    Args:
      path: the file the command writes (overwritten if it exists; missing parent folders are
        created later).
      option: the command-line option that named ``path``, for the message.
      suffixes: allowed lower-case suffixes such as ``(".png", ".pdf")``, or None for any.
    Returns:
      ``Path(path)``.
    Raises:
      ValueError: ``path`` is an existing folder, has a suffix not in ``suffixes``, or cannot
        be written.
    """
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{option} {path}: is a folder; {option} names a file")
    if suffixes is not None and path.suffix.lower() not in suffixes:
        found = repr(path.suffix) if path.suffix else "no extension"
        raise ValueError(f"{option} {path}: unsupported file type ({found}); use one of "
                         f"{', '.join(suffixes)}")
    if path.exists() and not os.access(path, os.W_OK):
        raise ValueError(f"{option} {path}: no permission to overwrite this file")
    _check_parent(path, option)
    return path


def plot_suffixes() -> tuple[str, ...]:
    """The file suffixes matplotlib's Agg canvas can write (``.png``, ``.pdf``, ``.svg``, ...),
    ``.png`` first."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    kinds = sorted(FigureCanvasAgg(Figure()).get_supported_filetypes())
    return tuple(["." + k for k in kinds if k == "png"] + ["." + k for k in kinds if k != "png"])
