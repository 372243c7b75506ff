"""The scan/vmap/chunk driver and the public ``track`` API, on a tiny centroid tracker."""

import os
import subprocess
import sys
import weakref
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jvtrack import api, sequences
from jvtrack.trackers import driver


class Out(NamedTuple):
    box: jax.Array
    score: jax.Array
    lost: jax.Array
    status: jax.Array


def _init(frame, box, image_hw, *, config, params, weights):
    return box


def _step(box, frame, image_hw, *, config, params, weights):
    """Re-center the box on the brightness centroid of the real (unpadded) image."""
    h, w = frame.shape[:2]
    inside = (jnp.arange(h)[:, None] < image_hw[0]) & (jnp.arange(w)[None, :] < image_hw[1])
    mass = frame[..., 0].astype(jnp.float32) * inside
    total = mass.sum() + 1e-6
    cy = (mass.sum(1) * jnp.arange(h)).sum() / total
    cx = (mass.sum(0) * jnp.arange(w)).sum() / total
    new = jnp.stack([cx - box[2] / 2 + params, cy - box[3] / 2, box[2], box[3]])
    lost = total < 1.0
    return new, Out(new, total, lost, jnp.where(lost, driver.LOST, driver.TRACKED))


TOY = driver.Tracker(
    name="toy", init=_init, step=_step, default_config=None, default_params=lambda: jnp.float32(0.0)
)


def _blob_sequence(t, h, w, seed):
    rng = np.random.default_rng(seed)
    frames = np.zeros((t, h, w, 3), np.uint8)
    centers = np.cumsum(rng.uniform(-2, 2, size=(t, 2)), 0) + [w / 2, h / 2]
    for i, (cx, cy) in enumerate(centers):
        frames[i, int(cy) - 2 : int(cy) + 3, int(cx) - 2 : int(cx) + 3] = 200
    return frames, np.array([centers[0, 0] - 4, centers[0, 1] - 4, 8, 8], np.float32)


def test_track_follows_blob():
    frames, box = _blob_sequence(12, 30, 40, 0)
    boxes = api.track(frames, box, method=TOY)
    assert boxes.shape == (12, 4) and boxes.dtype == np.float32
    np.testing.assert_array_equal(boxes[0], box)
    ys, xs = np.nonzero(frames[-1, ..., 0])
    np.testing.assert_allclose(boxes[-1, :2] + 4, [xs.mean(), ys.mean()], atol=1e-3)


def test_track_outputs_rows_and_frame_zero():
    frames, box = _blob_sequence(12, 30, 40, 3)
    outs = api.track_outputs(frames, box, method=TOY)
    assert type(outs).__name__ == "Out"
    assert outs.box.shape == (12, 4) and outs.score.shape == outs.lost.shape == (12,)
    assert outs.status.dtype == np.int32 and outs.lost.dtype == bool
    np.testing.assert_array_equal(outs.box, api.track(frames, box, method=TOY))
    # frame 0 is the initialization: the given box, score 1, tracked
    np.testing.assert_array_equal(outs.box[0], box)
    assert outs.score[0] == 1.0 and not outs.lost[0] and outs.status[0] == driver.TRACKED
    # later rows are the tracker's: the toy's score is the image mass, lost never on a blob
    np.testing.assert_allclose(outs.score[1:], 25 * 200.0, rtol=1e-4)
    assert not outs.lost.any()
    # the stream path gives the same rows, across chunks and for a one-frame sequence
    long_frames, long_box = _blob_sequence(api.CHUNK + 3, 30, 40, 6)
    stream = api.track_outputs(iter(long_frames), long_box, method=TOY)
    array = api.track_outputs(long_frames, long_box, method=TOY)
    for got, want in zip(stream, array):
        np.testing.assert_allclose(got, want, rtol=1e-5)
    for one in (
        api.track_outputs(frames[:1], box, method=TOY),
        api.track_outputs(iter(frames[:1]), box, method=TOY),
    ):
        np.testing.assert_array_equal(one.box, box[None])
        assert one.score.tolist() == [1.0] and one.status.tolist() == [driver.TRACKED]


def test_stream_equals_array_across_chunks():
    frames, box = _blob_sequence(api.CHUNK + 7, 30, 40, 1)
    np.testing.assert_allclose(
        api.track(iter(frames), box, method=TOY), api.track(frames, box, method=TOY), atol=1e-5
    )


def test_stream_holds_a_bounded_number_of_frames():
    """A stream's frames are copied into the two chunk buffers and let go: however long the
    stream, at most three of its frames are alive at once (frame 0, the last one copied, the
    one just drawn), so a long sequence is tracked in the memory of its chunks."""
    frames, box = _blob_sequence(8, 30, 40, 7)

    def most_alive(length: int) -> int:
        alive, most = [0], [0]

        def gone():
            alive[0] -= 1

        def stream():
            for i in range(length):
                frame = frames[i % len(frames)].copy()
                alive[0] += 1
                most[0] = max(most[0], alive[0])
                weakref.finalize(frame, gone)
                yield frame

        assert api.track(stream(), box, method=TOY).shape == (length, 4)
        return most[0]

    assert most_alive(2 * api.CHUNK + 1) == most_alive(6 * api.CHUNK + 1) == 3


def test_stream_chunks_bounded_in_bytes(monkeypatch):
    """Chunks hold at most CHUNK_BYTES of frames (here 3 frames: 7 chunks through the two
    buffers that take turns), with the array's boxes."""
    frames, box = _blob_sequence(20, 30, 40, 4)
    monkeypatch.setattr(api, "CHUNK_BYTES", 3 * frames[0].nbytes + 5)
    calls = []
    chunk = driver.track_chunk_bytes
    monkeypatch.setattr(driver, "track_chunk_bytes", lambda *a, **k: calls.append(
        ((a[2].shape[0] - 64) // frames[0].nbytes, int(a[4]))) or chunk(*a, **k))
    aligned = sequences.empty_frames(frames.shape)
    aligned[...] = frames
    np.testing.assert_array_equal(api.track(iter(frames), box, method=TOY),
                                  api.track(aligned, box, method=TOY))
    assert calls == [(3, 3)] * 6 + [(3, 1)]  # frames 1..19 after the first


def test_unaligned_arrays_are_read_in_place(monkeypatch):
    """A C-contiguous array off a 64-byte boundary (every offset that matters) is tracked in
    chunks that are byte views of its own memory, from the boundary at or before each chunk's
    first frame; only the last chunk, whose view would run past the array, is copied. The
    outputs are the aligned array's."""
    frames, box = _blob_sequence(20, 30, 40, 2)
    size = frames[0].nbytes
    monkeypatch.setattr(api, "CHUNK_BYTES", 3 * size + 5)  # 3 frames a chunk: 7 chunks
    aligned = sequences.empty_frames(frames.shape)
    aligned[...] = frames
    want = api.track_outputs(aligned, box, method=TOY)
    seen = []
    chunk = driver.track_chunk_bytes
    monkeypatch.setattr(driver, "track_chunk_bytes", lambda tracker, carry, data, offset, n, *a,
                        **k: seen.append((data.unsafe_buffer_pointer(), int(offset), int(n)))
                        or chunk(tracker, carry, data, offset, n, *a, **k))
    for shift in (1, 16, 48, 63):
        shifted = sequences.empty_frames((frames.size + shift,))[shift:].reshape(frames.shape)
        shifted[...] = frames
        assert not api.in_place(shifted)
        seen.clear()
        got = api.track_outputs(shifted, box, method=TOY)
        for g, w in zip(got, want):
            np.testing.assert_array_equal(g, w)
        base = shifted.ctypes.data
        assert [n for *_, n in seen] == [3] * 6 + [1]
        for i, (pointer, offset, _) in enumerate(seen[:-1]):  # in place: no copy
            assert pointer % 64 == 0 and offset < 64
            assert pointer + offset == base + (1 + 3 * i) * size
        assert not base <= seen[-1][0] < base + shifted.nbytes and seen[-1][1] == 0
    np.testing.assert_array_equal(api.track(shifted[:2], box, method=TOY), want.box[:2])


def test_strided_arrays_are_tracked_in_aligned_chunks(monkeypatch):
    """An array that is not contiguous, of more than CHUNK frames, goes through the chunked
    copy; one of at most CHUNK frames is copied at once; both with the aligned array's boxes."""
    frames, box = _blob_sequence(api.CHUNK + 5, 30, 40, 2)
    strided = np.zeros((frames.shape[0], 30, 80, 3), np.uint8)[:, :, ::2]
    strided[...] = frames
    assert not api.in_place(strided)
    calls = []
    stream = api._track_stream
    monkeypatch.setattr(api, "_track_stream", lambda *a, **k: calls.append(1) or stream(*a, **k))
    want = api.track(frames, box, method=TOY)
    np.testing.assert_array_equal(api.track(strided, box, method=TOY), want)
    assert len(calls) == 1
    np.testing.assert_array_equal(api.track(strided[:9], box, method=TOY), want[:9])
    assert len(calls) == 1


def test_track_many_equals_loop():
    """More sequences than threads, a one-frame sequence, different image sizes: each sequence
    gets exactly the boxes of ``track`` on it alone, in the given order."""
    seqs = [
        _blob_sequence(t, h, w, 10 + t)
        for t, h, w in [(11, 30, 40), (3, 24, 50), (1, 30, 40), (7, 20, 20), (9, 36, 30)]
    ]
    frames, boxes = [f for f, _ in seqs], [b for _, b in seqs]
    for workers in (1, 2, 8):
        batch = api.track_many(frames, boxes, method=TOY, workers=workers)
        assert [b.shape for b in batch] == [(len(f), 4) for f in frames]
        for (f, box), got in zip(seqs, batch):
            assert got.dtype == np.float32
            np.testing.assert_array_equal(got, api.track(f, box, method=TOY))


def test_track_many_does_not_retrace():
    """Sequences of shapes seen before compile nothing, aligned (track_sequence) or not (one
    chunk function per frame shape, whatever the offset or the length)."""
    seqs = [
        _blob_sequence(6, 30, 40, 20),
        _blob_sequence(8, 30, 40, 21),
        _blob_sequence(5, 30, 40, 22),
    ]

    def placed(frames, shift):
        out = sequences.empty_frames((frames.size + shift,))[shift:].reshape(frames.shape)
        out[...] = frames
        return out

    def compiled():
        return driver.track_sequence._cache_size(), driver.track_chunk_bytes._cache_size()

    for shift in (0, 16):
        api.track_many([placed(f, shift) for f, _ in seqs], [b for _, b in seqs], method=TOY)
    before = compiled()
    for shift in (0, 16, 40):
        api.track_many([placed(f[::-1], shift) for f, _ in seqs[::-1]],
                       [b + 1 for _, b in seqs], method=TOY)
    api.track_many([placed(f[:4], 16) for f, _ in seqs], [b for _, b in seqs], method=TOY)
    assert compiled() == before


def test_track_many_bad_input():
    frames, box = _blob_sequence(4, 30, 40, 23)
    with pytest.raises(ValueError, match="at least one sequence"):
        api.track_many([], [], method=TOY)
    with pytest.raises(ValueError, match="1 sequences but 2 boxes"):
        api.track_many([frames], [box, box], method=TOY)
    with pytest.raises(ValueError, match="workers must be >= 1"):
        api.track_many([frames], [box], method=TOY, workers=0)
    with pytest.raises(ValueError, match="sequence 1 frames must be uint8"):
        api.track_many([frames, frames.astype(np.float32)], [box, box], method=TOY)
    with pytest.raises(ValueError, match="box of sequence 1"):
        api.track_many([frames, frames], [box, [500, 500, 4, 4]], method=TOY)


def test_track_timed():
    frames, box = _blob_sequence(6, 30, 40, 24)
    timed = api.track_timed(frames, box, method=TOY, repeats=3)
    np.testing.assert_array_equal(timed.boxes, api.track(frames, box, method=TOY))
    assert timed.track_s > 0 and timed.compile_s >= 0 and timed.fps == 5 / timed.track_s
    with pytest.raises(ValueError, match="repeats must be >= 1"):
        api.track_timed(frames, box, method=TOY, repeats=0)


def test_same_shapes_do_not_retrace():
    frames, box = _blob_sequence(6, 30, 40, 4)
    api.track(frames, box, method=TOY)
    before = driver.track_sequence._cache_size()
    api.track(frames[::-1].copy(), box + 1, method=TOY)
    assert driver.track_sequence._cache_size() == before


@pytest.mark.parametrize(
    "box, message",
    [
        ([1, 2, 3], "4 finite numbers"),
        ([1, 2, 0, 5], "positive width and height"),
        ([100, 2, 5, 5], "does not overlap"),
        ([1, np.nan, 5, 5], "4 finite numbers"),
    ],
)
def test_bad_boxes(box, message):
    frames, _ = _blob_sequence(3, 30, 40, 5)
    with pytest.raises(ValueError, match=message):
        api.track(frames, box, method=TOY)


def test_bad_frames():
    with pytest.raises(ValueError, match="uint8"):
        api.track(np.zeros((3, 10, 10, 3), np.float32), [1, 1, 3, 3], method=TOY)
    with pytest.raises(ValueError, match=r"\(T, H, W, 3\)"):
        api.track(np.zeros((3, 10, 10), np.uint8), [1, 1, 3, 3], method=TOY)
    with pytest.raises(ValueError, match="no frames"):
        api.track(iter([]), [1, 1, 3, 3], method=TOY)


def test_method_is_a_name_or_a_tracker():
    """A Tracker object is used as it is; a bad name or a value of another type is refused with
    the choices; a tracker without a track-ability check says so."""
    from jvtrack.trackers import METHODS, color, get_tracker

    assert get_tracker(TOY) is TOY
    assert get_tracker("color") is color.TRACKER
    frames, box = _blob_sequence(3, 30, 40, 6)
    with pytest.raises(ValueError, match="unknown tracking method 'nope'; choose one of " +
                       ", ".join(METHODS)):
        api.track(frames, box, method="nope")
    with pytest.raises(TypeError, match="method must be a name .* or a .*Tracker, got int"):
        api.track(frames, box, method=42)
    with pytest.raises(ValueError, match="tracker 'toy' has no trackability check"):
        api.trackability(frames[0], box, method=TOY)


SHARDED_BATCH_RUN = """
import sys
import jax
import numpy as np
sys.path.insert(0, sys.argv[1])
from test_driver import TOY, _blob_sequence
from jvtrack.trackers import driver

assert len(jax.local_devices()) == 2, jax.local_devices()
seqs = [_blob_sequence(t, 30, 40, seed) for seed, t in enumerate((12, 8, 10))]
boxes = np.stack([b for _, b in seqs])
frames, _, lengths, hws = driver.pad_batch([f for f, _ in seqs], [b[None] for b in boxes])
kw = dict(config=None, params=np.float32(0.5))
one = driver._track_batch_one_device(TOY, frames, boxes, lengths, hws, weights=None, **kw)
for n in (3, 2):  # 3: padded to 4 with a copy of the first sequence
    sharded = driver.track_batch(TOY, frames[:n], boxes[:n], lengths[:n], hws[:n], **kw)
    for got, want in zip(sharded, one):
        np.testing.assert_array_equal(np.asarray(got), np.asarray(want)[:n])
print("devices", len(sharded.box.sharding.device_set), "rows", sharded.box.shape[0])
"""


def test_track_batch_sharded_over_two_devices():
    """With two (forced host) devices the batch is split over a mesh of both, padded when odd,
    and gives exactly the one-device vmapped outputs; the flag only acts before jax starts, so
    the run is a fresh process."""
    env = {**os.environ, "JAX_PLATFORMS": "cpu",
           "XLA_FLAGS": "--xla_force_host_platform_device_count=2"}
    run = subprocess.run([sys.executable, "-c", SHARDED_BATCH_RUN, str(Path(__file__).parent)],
                         env=env, capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert run.stdout.split() == ["devices", "2", "rows", "2"]


def test_track_batch_steps_with_the_config_its_init_states_choose():
    """``batch_config`` sees the batch's init states (the boxes, batched) and the config it
    returns is the one the batch steps with: here a static offset added to every step's x, so
    the boxes move by it; without the hook the config is used as given."""
    def _offset_step(box, frame, image_hw, *, config, params, weights):
        new, out = _step(box, frame, image_hw, config=config, params=params, weights=weights)
        new = new + jnp.asarray([config, 0.0, 0.0, 0.0])
        return new, out._replace(box=new)

    seen = []

    def choose(config, states):
        seen.append(np.asarray(states).shape)
        return 3.0 if bool(jnp.all(states[:, 2] == 8)) else config

    seqs = [_blob_sequence(t, 30, 40, seed) for seed, t in enumerate((12, 8))]
    boxes = np.stack([b for _, b in seqs])
    frames, _, lengths, hws = driver.pad_batch([f for f, _ in seqs], [b[None] for b in boxes])
    kw = dict(params=np.float32(0.0))
    plain = TOY._replace(step=_offset_step)
    hooked = plain._replace(batch_config=choose)
    given = driver.track_batch(plain, frames, boxes, lengths, hws, config=0.0, **kw)
    chosen = driver.track_batch(hooked, frames, boxes, lengths, hws, config=0.0, **kw)
    want = driver.track_batch(plain, frames, boxes, lengths, hws, config=3.0, **kw)
    assert seen == [(2, 4)]
    np.testing.assert_array_equal(np.asarray(chosen.box), np.asarray(want.box))
    assert not np.array_equal(np.asarray(given.box), np.asarray(want.box))
