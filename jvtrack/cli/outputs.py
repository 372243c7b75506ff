"""Output paths of the command line, checked before any work starts.

A command that would fail only when it writes (an ``--out`` naming an existing file where a
folder is expected, a folder where a file is expected, a place it cannot write, a ``--plot`` of
a type matplotlib cannot write) raises ValueError naming the option here, so the user loses no
work and nothing is left half-written. Whether a place can be written is found by writing
there: a probe file is created and removed (with any folders made for it), since a permission
check (``os.access``) answers yes to root on read-only file systems such as ``/proc``.
"""
from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path


@contextlib.contextmanager
def _made_folders(folder: Path, option: str, target: Path):
    """Create ``folder`` and its missing parents for the body, then remove the ones created.

    Raises:
      ValueError: an ancestor of ``folder`` is a file, or a folder cannot be created.
    """
    missing = []
    parent = folder.absolute()
    while not parent.exists():
        missing.append(parent)
        parent = parent.parent
    if not parent.is_dir():
        raise ValueError(f"{option} {target}: {parent} is a file, not a folder")
    made = []
    try:
        for path in reversed(missing):
            try:
                path.mkdir()
            except OSError as e:
                raise ValueError(f"{option} {target}: cannot create the folder {path} "
                                 f"({e.strerror or e})") from None
            made.append(path)
        yield
    finally:
        for path in reversed(made):
            with contextlib.suppress(OSError):
                path.rmdir()


def _probe_folder(folder: Path, option: str, target: Path) -> None:
    """Create and remove a probe file in ``folder`` (made for the probe if missing)."""
    with _made_folders(folder, option, target):
        try:
            fd, probe = tempfile.mkstemp(prefix=".jvtrack-probe-", dir=folder)
        except OSError as e:
            raise ValueError(f"{option} {target}: cannot write in {folder} "
                             f"({e.strerror or e})") from None
        os.close(fd)
        os.remove(probe)


def _open_probe(path: Path, mode: str, option: str, what: str) -> None:
    """Open ``path`` in ``mode`` and close it (nothing written); a ValueError naming ``option``
    and what could not be done (``what``) if the system refuses."""
    try:
        with open(path, mode):
            pass
    except OSError as e:
        raise ValueError(f"{option} {path}: cannot {what} ({e.strerror or e})") from None


def _probe_file(path: Path, option: str) -> None:
    """Open an existing ``path`` for appending (nothing is written), or create and remove it."""
    if path.exists():
        _open_probe(path, "ab", option, "overwrite this file")
        return
    with _made_folders(path.parent, option, path):
        _open_probe(path, "xb", option, "write this file")
        os.remove(path)


def check_folder(path, *, names=(), option: str = "--out") -> Path:
    """An output folder, checked before the work by writing a probe file in it.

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
    for name in names:
        if (path / name).is_dir():
            raise ValueError(f"{option} {path}: {path / name} is a folder, so the output file "
                             f"{name} cannot be written")
    _probe_folder(path, option, path)
    return path


def check_file(path, *, option: str = "--out", suffixes=None) -> Path:
    """An output file, checked before the work by creating and removing it (or, when it exists,
    opening it for appending, which changes nothing).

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
    _probe_file(path, option)
    return path


def plot_suffixes() -> tuple[str, ...]:
    """The file suffixes matplotlib's Agg canvas can write (``.png``, ``.pdf``, ``.svg``, ...),
    ``.png`` first."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    kinds = sorted(FigureCanvasAgg(Figure()).get_supported_filetypes())
    return tuple(["." + k for k in kinds if k == "png"] + ["." + k for k in kinds if k != "png"])
