"""Image sequences with ground truth: find them, load them, decode their frames ahead of use.

One module per job: :mod:`~jvtrack.sequences.layout` (OTB / UAV123 / LaSOT / VOT / GOT-10k
sequence folders, plain image folders, videos), :mod:`~jvtrack.sequences.datasets` (whole
benchmarks in their published layouts: OTB-100, UAV123, LaSOT, GOT-10k, VOT),
:mod:`~jvtrack.sequences.groundtruth` (ground-truth text files),
:mod:`~jvtrack.sequences.checks` (boxes given or read), :mod:`~jvtrack.sequences.decoding`
(frames decoded in threads into aligned arrays) and :mod:`~jvtrack.sequences.gray` (gray
versions of sequences). The names below are the public API;
``from jvtrack import sequences; sequences.load_sequence(...)`` is the usual way in.
"""
from jvtrack.sequences.checks import check_first_box, parse_box
from jvtrack.sequences.datasets import UAV123_ATTRIBUTES, find_sequences, is_sequence_folder
from jvtrack.sequences.decoding import (
    bgr_to_rgb,
    empty_frames,
    in_background,
    iter_frames,
    load_frames,
)
from jvtrack.sequences.gray import GRAY_SUFFIX, gray_frame, gray_version, original_name
from jvtrack.sequences.groundtruth import read_groundtruth, write_boxes
from jvtrack.sequences.layout import IMAGE_SUFFIXES, load_sequence
from jvtrack.sequences.sequence import Sequence, SequenceError

__all__ = [
    "GRAY_SUFFIX",
    "IMAGE_SUFFIXES",
    "UAV123_ATTRIBUTES",
    "Sequence",
    "SequenceError",
    "bgr_to_rgb",
    "check_first_box",
    "empty_frames",
    "find_sequences",
    "in_background",
    "gray_frame",
    "gray_version",
    "is_sequence_folder",
    "iter_frames",
    "load_frames",
    "load_sequence",
    "original_name",
    "parse_box",
    "read_groundtruth",
    "write_boxes",
]
