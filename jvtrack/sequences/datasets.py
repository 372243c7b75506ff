"""Whole benchmarks in their published folder layouts: find every sequence, its ground truth and
its attributes under a path.

:func:`find_sequences` takes a sequence folder (any layout of :mod:`jvtrack.sequences.layout`), a
folder of sequence folders, or a benchmark's root:

- **OTB-100** (OTB-2013, TC-128, ...): a folder of sequence folders. A folder with several
  targets (Jogging, Skating2: ``groundtruth_rect.1.txt``, ``groundtruth_rect.2.txt``) gives one
  sequence per target, ``Jogging-1`` and ``Jogging-2`` (the names of OTB's result files); a
  folder whose one numbered file is not empty (Human4's ``groundtruth_rect.2.txt``) keeps its
  name. The five sequences whose ground truth covers part of the images (David 300-770,
  Diving, Football1, Freeman3, Freeman4) take the benchmark's frame ranges.
- **UAV123 / UAV20L / UAV123@10fps**: a root with ``anno/<SUBSET>/<name>.txt`` and
  ``data_seq/<SUBSET>/<folder>/``; the subset is ``UAV123`` when the root has it, else its only
  one (point at ``anno/<SUBSET>`` to pick another). Several sequences cut from one video
  (``bird1_1`` ... ``bird1_3`` from ``data_seq/UAV123/bird1``) take their frames from the
  benchmark's ``configSeqs.m`` (its toolkit's file, looked for in the root and in ``anno/``),
  a sequence with its own folder and as many images as rows needs none. Rows are 1-based (OTB's
  toolkit), ``NaN`` rows mark an absent target. ``anno/<SUBSET>/att/<name>.txt`` (12 flags)
  gives the tags :data:`UAV123_ATTRIBUTES`.
- **LaSOT**: a root of class folders (``airplane/airplane-1/img/``, ``groundtruth.txt``,
  ``full_occlusion.txt``, ``out_of_view.txt``), or one class folder; the class is the tag
  ``class:<name>``, the two flag files are ``frame_tags``.
- **GOT-10k**: one split folder (``val/``, ``test/``, ``train/``, with ``list.txt``); its root
  (holding the splits) is refused with a message that names them, as each split is its own
  protocol.
- **VOT** (the toolkit's ``sequences/`` folder): ``list.txt`` names the sequences in order;
  each is a VOT folder (``color/`` images, ``groundtruth.txt``, ``*.tag`` files).

A folder with a ``list.txt`` is read in that list's order; otherwise sequences are sorted by name.
"""
from __future__ import annotations

import re
from pathlib import Path

from jvtrack.sequences.groundtruth import SEPARATORS
from jvtrack.sequences.layout import (
    OTB_GROUNDTRUTH,
    VOT_GROUNDTRUTH,
    annotated_sequence,
    load_sequence,
    otb_tags,
    otb_target_files,
    stored_frame_range,
)
from jvtrack.sequences.sequence import Sequence, SequenceError

UAV123_ATTRIBUTES = ("SV", "ARC", "LR", "FM", "FOC", "POC", "OV", "BC", "IV", "VC", "CM", "SOB")
UAV123_CONFIG = "configSeqs.m"
GOT10K_SPLITS = ("train", "val", "test")
# one entry of configSeqs.m: struct('name','bird1_1','path','..\data_seq\UAV123\bird1\',
# 'startFrame',1,'endFrame',253, ...)
_UAV_ENTRY = re.compile(r"'name'\s*,\s*'([^']+)'\s*,\s*'path'\s*,\s*'([^']*)'\s*,\s*"
                        r"'startFrame'\s*,\s*(\d+)\s*,\s*'endFrame'\s*,\s*(\d+)")


def is_sequence_folder(path) -> bool:
    """Whether ``path`` is a folder with ground truth (OTB/UAV123, LaSOT, VOT, GOT-10k, or OTB's
    numbered targets)."""
    path = Path(path)
    return ((path / OTB_GROUNDTRUTH).is_file() or (path / VOT_GROUNDTRUTH).is_file()
            or bool(otb_target_files(path)))


def _folder_sequences(folder: Path) -> list[Sequence]:
    """A sequence folder's sequences: one, or one per target of an OTB folder with several."""
    if (folder / OTB_GROUNDTRUTH).is_file() or (folder / VOT_GROUNDTRUTH).is_file():
        return [load_sequence(folder)]
    targets = otb_target_files(folder)
    named = len(targets) > 1
    return [annotated_sequence(f"{folder.name}-{gt.name.split('.')[1]}" if named else folder.name,
                               gt, folder / "img", one_based=True,
                               frame_range=stored_frame_range(folder), tags=otb_tags(folder))
            for gt in targets]


def _listed(folder: Path) -> list[Path] | None:
    """The sequence folders ``list.txt`` names (VOT, GOT-10k), in its order; None without one."""
    listing = folder / "list.txt"
    if not listing.is_file():
        return None
    names = [line.strip() for line in listing.read_text().splitlines() if line.strip()]
    missing = [n for n in names if not is_sequence_folder(folder / n)]
    if missing:
        raise SequenceError(f"{listing}: {len(missing)} listed sequences are not sequence folders "
                            f"beside it (first: {missing[0]})")
    return [folder / n for n in names]


def _uav_subset(path: Path) -> tuple[Path, Path] | None:
    """``(anno/<SUBSET>, root)`` when ``path`` is a UAV123 root or one of its ``anno`` subsets."""
    if (path / "anno").is_dir() and (path / "data_seq").is_dir():
        subsets = sorted(p for p in (path / "anno").iterdir() if p.is_dir())
        if not subsets:
            raise SequenceError(f"{path / 'anno'}: no subset folder (UAV123, UAV20L, ...)")
        chosen = [p for p in subsets if p.name == "UAV123"] or subsets
        if len(chosen) > 1:
            raise SequenceError(f"{path / 'anno'}: several subsets "
                                f"({', '.join(p.name for p in chosen)}); point at one of them")
        return chosen[0], path
    if path.parent.name == "anno" and (path.parent.parent / "data_seq").is_dir():
        return path, path.parent.parent
    return None


def _uav_config(root: Path) -> dict[str, tuple[Path, str, int, int]]:
    """``{name: (configSeqs.m, image folder name, first, last)}`` from the benchmark's
    configSeqs.m, if any."""
    for config in (root / UAV123_CONFIG, root / "anno" / UAV123_CONFIG):
        if config.is_file():
            entries = {}
            for name, folder, first, last in _UAV_ENTRY.findall(config.read_text()):
                parts = [p for p in re.split(r"[\\/]", folder) if p]
                entries[name] = (config, parts[-1] if parts else name, int(first), int(last))
            if not entries:
                raise SequenceError(f"{config}: no struct('name',...,'path',...,'startFrame',...,"
                                    "'endFrame',...) entries")
            return entries
    return {}


def _uav_tags(att: Path) -> tuple[str, ...]:
    if not att.is_file():
        return ()
    flags = [f for f in SEPARATORS.split(att.read_text().strip()) if f]
    if len(flags) != len(UAV123_ATTRIBUTES) or set(flags) - {"0", "1"}:
        raise SequenceError(f"{att}: expected {len(UAV123_ATTRIBUTES)} flags 0/1 "
                            f"({', '.join(UAV123_ATTRIBUTES)})")
    return tuple(a for a, f in zip(UAV123_ATTRIBUTES, flags) if f == "1")


def _uav_sequences(anno: Path, root: Path) -> list[Sequence]:
    images = root / "data_seq" / anno.name
    config = _uav_config(root)
    found = []
    for gt in sorted(anno.glob("*.txt"), key=lambda p: p.stem):
        name = gt.stem
        tags = _uav_tags(anno / "att" / gt.name)
        if name in config:
            config_file, folder, first, last = config[name]
            found.append(annotated_sequence(name, gt, images / folder, one_based=True,
                                            frame_range=(config_file, first, last), tags=tags))
        elif (images / name).is_dir():
            found.append(annotated_sequence(name, gt, images / name, one_based=True, tags=tags))
        else:
            raise SequenceError(
                f"{gt}: no image folder {images / name}, and no {UAV123_CONFIG} in {root} or "
                f"{root / 'anno'} to say which frames of which folder it annotates (the file "
                "comes with the benchmark's toolkit)")
    if not found:
        raise SequenceError(f"{anno}: no annotation files (<name>.txt)")
    return found


def _is_lasot_root(path: Path) -> bool:
    """A folder of class folders whose subfolders are ``<class>-<n>`` sequences."""
    for sub in path.iterdir():
        if sub.is_dir() and (sub / f"{sub.name}-1" / VOT_GROUNDTRUTH).is_file():
            return True
    return False


def _sequences_at(path: Path) -> list[Sequence]:
    if not path.is_dir():
        raise SequenceError(f"{path}: not a folder")
    uav = _uav_subset(path)
    if uav is not None:
        return _uav_sequences(*uav)
    if is_sequence_folder(path):
        return _folder_sequences(path)
    splits = [s for s in GOT10K_SPLITS if (path / s / "list.txt").is_file()]
    if splits:
        raise SequenceError(f"{path}: a GOT-10k root; point at one split "
                            f"({', '.join(str(path / s) for s in splits)})")
    listed = _listed(path)
    if listed is not None:
        return [seq for folder in listed for seq in _folder_sequences(folder)]
    if _is_lasot_root(path):
        classes = sorted(p for p in path.iterdir() if p.is_dir())
        return [seq for c in classes for seq in _sequences_in(c)]
    found = _sequences_in(path)
    if not found:
        raise SequenceError(
            f"{path}: no sequence found ({OTB_GROUNDTRUTH} or {VOT_GROUNDTRUTH} in it or in "
            "its subfolders, nor a benchmark root: UAV123, LaSOT, GOT-10k split, VOT list.txt)"
        )
    return found


def _sequences_in(folder: Path) -> list[Sequence]:
    """The sequences of a folder's sequence subfolders, sorted by name (LaSOT's ``bird-2``
    before ``bird-10``: by the number after the class)."""
    def order(p: Path):
        stem, _, number = p.name.rpartition("-")
        return (stem, int(number)) if number.isdigit() else (p.name, -1)

    subs = sorted((p for p in folder.iterdir() if p.is_dir() and is_sequence_folder(p)), key=order)
    return [seq for p in subs for seq in _folder_sequences(p)]


def find_sequences(paths, *, names=None) -> list[Sequence]:
    """Annotated sequences under the given paths (see the module docstring for the layouts).

    Args:
      paths: one path or several; each is a sequence folder, a folder of sequence folders, or a
        benchmark's root.
      names: None (all), or the sequence names to keep.
    Returns:
      the :class:`Sequence` of each, in order.
    Raises:
      SequenceError: a path is missing or holds no annotated sequence, a sequence is bad, or a
        name in ``names`` is not among them.
    """
    if isinstance(paths, (str, Path)):
        paths = [paths]
    found = [seq for path in map(Path, paths) for seq in _sequences_at(path)]
    if names is None:
        return found
    missing = set(names) - {seq.name for seq in found}
    if missing:
        raise SequenceError(f"no sequence named {', '.join(sorted(missing))}")
    return [seq for seq in found if seq.name in set(names)]

