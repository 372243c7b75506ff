"""Small image folders, OTB folders and videos written for the sequence tests."""
from pathlib import Path
from types import SimpleNamespace

import cv2
import numpy as np
import pytest

H, W = 24, 32
ROWS = ["3,5,8,6", "4\t5\t8\t6", "5 5 8 6", "6,  5, 8,6", "7,5,8,6"]  # OTB rows, mixed delimiters


def frame(i: int) -> np.ndarray:
    """(H, W, 3) uint8 BGR test frame, different per index (a bright square moving right)."""
    img = np.full((H, W, 3), 40, np.uint8)
    img[4:12, 2 + i : 10 + i] = (30, 60, 220)  # BGR: red-ish square
    return img


def write_images(folder: Path, n: int, *, digits: int = 4, start: int = 1,
                 suffix: str = ".jpg") -> list[Path]:
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for i in range(n):
        p = folder / f"{start + i:0{digits}d}{suffix}"
        assert cv2.imwrite(str(p), frame(i))
        paths.append(p)
    return paths


def otb_folder(root: Path, rows: list[str], n_images: int, name: str = "seq") -> Path:
    folder = root / name
    write_images(folder / "img", n_images)
    (folder / "groundtruth_rect.txt").write_text("\n".join(rows) + "\n")
    return folder


def write_video(path: Path, n: int) -> Path:
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 10, (W, H))
    assert writer.isOpened()
    for i in range(n):
        writer.write(frame(i))
    writer.release()
    return path


@pytest.fixture
def files():
    """The helpers above: ``files.otb_folder(tmp_path, files.ROWS, 5)`` and so on."""
    return SimpleNamespace(H=H, W=W, ROWS=ROWS, frame=frame, write_images=write_images,
                           otb_folder=otb_folder, write_video=write_video)
