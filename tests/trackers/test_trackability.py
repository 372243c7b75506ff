import jax
import jax.numpy as jnp
import numpy as np

from jvtrack.trackers import trackability


def test_score_counts_box_and_surround_votes():
    rng = np.random.default_rng(0)
    votes = rng.random((12, 14)) > 0.6
    in_box = np.zeros((12, 14), bool)
    in_box[3:8, 4:10] = True
    inside = np.ones((12, 14), bool)
    inside[:, 12:] = False  # the window reaches past the image
    s_t = np.sum(votes & in_box & inside)
    s_b = np.sum(votes & ~in_box & inside)
    want = (s_t - s_b) / np.sum(in_box & inside)
    got = jax.jit(trackability.score)(votes, in_box, inside)
    assert got.dtype == np.float32 and float(got) == np.float32(want)
    # every box pixel votes target and no surround pixel: 1 (tracked); an empty box does not
    # divide by zero
    assert float(trackability.score(in_box, in_box, inside)) == 1.0
    assert float(trackability.score(votes, np.zeros_like(in_box), inside)) == -np.sum(
        votes & inside
    )


def test_verdicts_at_the_thresholds():
    verdicts = [int(trackability.from_score(s).verdict) for s in (0.51, 0.5, 0.21, 0.2, -1.0)]
    assert verdicts == [
        trackability.TRACKABLE,
        trackability.MAY_BE_TRACKED,
        trackability.MAY_BE_TRACKED,
        trackability.CANNOT_BE_TRACKED,
        trackability.CANNOT_BE_TRACKED,
    ]
    check = trackability.describe(trackability.from_score(0.532))
    assert check == (np.float32(0.532), "tracked") and type(check.score) is float
    assert str(check) == "0.532 (tracked)"
    low = trackability.describe(trackability.from_score(-0.25))
    assert str(low) == "-0.250 (cannot be tracked)"


def test_api_returns_the_trackers_score_and_verdict():
    """``jvtrack.api.trackability`` is the tracker's check read back: the score as a float and
    the verdict in words, the same for the method's name and its Tracker object."""
    from jvtrack import api, synthetic
    from jvtrack.trackers import color

    seq = synthetic.make_sequence(num_frames=2, height=96, width=128, seed=0)
    hw = jnp.asarray(seq.frames.shape[1:3], jnp.int32)
    check = jax.jit(color.trackability, static_argnames="config")  # the API's check is jitted
    want = check(seq.frames[0], seq.boxes[0], hw, config=color.DEFAULT,
                 params=color.default_params(), weights=None)
    for method in ("color", color.TRACKER):
        got = api.trackability(seq.frames[0], seq.boxes[0], method=method)
        assert type(got.score) is float and got.score == float(want.score)
        assert got.verdict == trackability.VERDICTS[int(want.verdict)]
