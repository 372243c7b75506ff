"""Chessboard model and corner detection (cv2 at the I/O edge; numpy in, numpy out)."""

import dataclasses
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

import cv2
import numpy as np


@dataclasses.dataclass(frozen=True)
class Board:
    """A planar chessboard: ``cols`` x ``rows`` inner corners, squares ``square`` units wide."""

    cols: int  # inner corners per row (OpenCV patternSize[0])
    rows: int  # inner corners per column (patternSize[1])
    square: float = 1.0  # side of one square, in the unit the calibration reports T in

    def __post_init__(self):
        if self.cols < 2 or self.rows < 2:
            raise ValueError(f"board: need at least 2x2 inner corners, got {self.cols}x{self.rows}")
        if not self.square > 0:
            raise ValueError(f"board: square size must be positive, got {self.square}")

    @property
    def num_corners(self) -> int:
        return self.cols * self.rows

    def object_points(self) -> np.ndarray:
        """(cols * rows, 3) float64 corner coordinates on the board plane z = 0, in the order
        cv2.findChessboardCorners reports them (row by row, x fastest)."""
        j, i = np.meshgrid(np.arange(self.cols), np.arange(self.rows))
        xy = np.stack([j.ravel(), i.ravel()], axis=-1) * self.square
        return np.concatenate([xy, np.zeros((xy.shape[0], 1))], axis=-1).astype(np.float64)


def parse_board(text: str, *, square: float = 1.0) -> Board:
    """``"9x6"`` -> Board(9, 6, square). Raises ValueError naming the argument on bad input."""
    parts = text.lower().split("x")
    if len(parts) != 2 or not all(p.isdigit() for p in parts):
        raise ValueError(f"--board: expected COLSxROWS inner corners such as 9x6, got {text!r}")
    return Board(int(parts[0]), int(parts[1]), float(square))


class Detections(NamedTuple):
    """Chessboard corners found in a list of images."""

    corners: np.ndarray  # (V, N, 2) float64 pixel corners of the V images where found
    found: list  # V paths (str) of those images, in input order
    failed: list  # paths (str) of images where no board was found
    image_size: tuple  # (width, height) px, common to all images


def detect_corners(image: np.ndarray, board: Board):
    """Corners of ``board`` in one gray or BGR uint8 image, or None when not found.

    Returns (N, 2) float64 pixel coordinates, refined by cv2.cornerSubPix (11x11 window).
    """
    gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    ok, corners = cv2.findChessboardCorners(gray, (board.cols, board.rows), flags=flags)
    if not ok:
        return None
    criteria = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 30, 1e-3)
    corners = cv2.cornerSubPix(gray, corners, (11, 11), (-1, -1), criteria)
    return corners.reshape(-1, 2).astype(np.float64)


def detect(paths: Sequence, board: Board) -> Detections:
    """Detect ``board`` in every image file of ``paths``.

    Raises ValueError for an empty list, an unreadable file or images of different sizes;
    images where the board is not found are listed in ``failed``, not raised.
    """
    if len(paths) == 0:
        raise ValueError("images: no image files given")
    corners, found, failed, size = [], [], [], None
    for path in map(str, paths):
        if not Path(path).is_file():
            raise ValueError(f"{path}: no such image file")
        image = cv2.imread(path, cv2.IMREAD_GRAYSCALE)
        if image is None:
            raise ValueError(f"{path}: cv2 cannot read this file as an image")
        this_size = (image.shape[1], image.shape[0])
        if size is not None and this_size != size:
            raise ValueError(
                f"{path}: image size {this_size} differs from the first image's {size}"
            )
        size = this_size
        c = detect_corners(image, board)
        if c is None:
            failed.append(path)
        else:
            corners.append(c)
            found.append(path)
    stacked = np.stack(corners) if corners else np.zeros((0, board.num_corners, 2))
    return Detections(corners=stacked, found=found, failed=failed, image_size=size)
