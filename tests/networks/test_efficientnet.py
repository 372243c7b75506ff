"""EfficientNet-Lite0: the converted layers against a numpy reference of the same layers (batch
norm unfolded, convolutions as explicit window sums), and the classifier on a real photo."""
import cv2
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import skimage.data

from jvtrack.networks import efficientnet as effnet
from jvtrack.networks import weights

CATS = range(281, 294)  # ImageNet's domestic (281-285) and wild cats (286-293)


def _bn(x, state, name):
    g, b = state[f"{name}.weight"], state[f"{name}.bias"]
    m, v = state[f"{name}.running_mean"], state[f"{name}.running_var"]
    return (x - m) / np.sqrt(v + weights.BN_EPS) * g + b


def _np_conv(x, w, stride, groups=1):
    """Reference convolution, TF SAME padding: x (H, W, Cin), w torch (Cout, Cin/g, k, k)."""
    k = w.shape[2]
    h, wd, cin = x.shape
    (pt, pb), (pl, pr) = effnet.same_pads(h, k, stride), effnet.same_pads(wd, k, stride)
    xp = np.pad(x, ((pt, pb), (pl, pr), (0, 0)))
    oh, ow = -(-h // stride), -(-wd // stride)
    out = np.zeros((oh, ow, w.shape[0]))
    for dy in range(k):
        for dx in range(k):
            win = xp[dy:dy + stride * (oh - 1) + 1:stride, dx:dx + stride * (ow - 1) + 1:stride]
            if groups == 1:
                out += win @ w[:, :, dy, dx].T
            else:
                out += win * w[:, 0, dy, dx]
    return out


def _np_block(x, state, i, spec):
    p = f"_blocks.{i}"
    y = x
    if spec.expand != 1:
        y = _bn(_np_conv(y, state[f"{p}._expand_conv.weight"], 1), state, f"{p}._bn0")
        y = np.clip(y, 0, 6)
    y = _np_conv(y, state[f"{p}._depthwise_conv.weight"], spec.stride, groups=y.shape[-1])
    y = np.clip(_bn(y, state, f"{p}._bn1"), 0, 6)
    y = _bn(_np_conv(y, state[f"{p}._project_conv.weight"], 1), state, f"{p}._bn2")
    return y + x if spec.stride == 1 and spec.cin == spec.cout else y


def test_layers_match_numpy_reference(state_dict, backbone):
    """Each layer is fed the reference's input, so every comparison checks one layer."""
    rng = np.random.default_rng(0)
    x = rng.normal(size=(34, 46, 3))  # odd-by-even sizes: both SAME padding cases
    ref = np.clip(_bn(_np_conv(x, state_dict["_conv_stem.weight"], 2), state_dict, "_bn0"), 0, 6)
    apply = jax.jit(lambda module, p, x: module.apply({"params": p}, x), static_argnums=0)
    got = apply(effnet.Stem(), backbone["stem"], jnp.asarray(x, jnp.float32)[None])
    np.testing.assert_allclose(got[0], ref, rtol=1e-4, atol=1e-4)
    for i, spec in enumerate(effnet.BLOCKS):
        out = _np_block(ref, state_dict, i, spec)
        got = apply(effnet.MBConv(spec), backbone[f"blocks_{i}"],
                    jnp.asarray(ref, jnp.float32)[None])[0]
        scale = np.abs(out).max()
        np.testing.assert_allclose(got, out, atol=2e-5 * scale + 1e-5, err_msg=f"block {i}")
        ref = out
    head = np.clip(_bn(_np_conv(ref, state_dict["_conv_head.weight"], 1), state_dict, "_bn1"), 0, 6)
    logits = head.mean(axis=(0, 1)) @ state_dict["_fc.weight"].T + state_dict["_fc.bias"]
    feats = effnet.relu6(apply(effnet.Pointwise(effnet.FEATURES), backbone["head"],
                               jnp.asarray(ref, jnp.float32)))
    np.testing.assert_allclose(feats, head, rtol=1e-4, atol=1e-4)
    got = effnet.classify(backbone, jnp.asarray(head, jnp.float32)[None])[0]
    np.testing.assert_allclose(got, logits, rtol=1e-4, atol=1e-4)


def test_shifted_depthwise_equals_grouped_conv():
    rng = np.random.default_rng(1)
    for k, s, size in ((3, 1, 9), (5, 2, 10)):
        x = jnp.asarray(rng.normal(size=(1, size, size + 3, 6)), jnp.float32)
        kernel = jnp.asarray(rng.normal(size=(k, k, 6)), jnp.float32)
        params = {"params": {"kernel": kernel, "bias": jnp.zeros(6)}}
        got = effnet.Depthwise(k, s).apply(params, x)
        pads = (effnet.same_pads(size, k, s), effnet.same_pads(size + 3, k, s))
        want = jax.lax.conv_general_dilated(x, kernel[:, :, None, :], (s, s), pads,
                                            feature_group_count=6,
                                            dimension_numbers=("NHWC", "HWIO", "NHWC"))
        np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-5)


@pytest.fixture(scope="module")
def run(backbone):
    return jax.jit(effnet.features)


def test_cat_photo_top_classes(backbone, run):
    cat = cv2.resize(skimage.data.chelsea(), (224, 224), interpolation=cv2.INTER_AREA)
    probs = np.asarray(jax.nn.softmax(effnet.classify(backbone, run(backbone, cat[None]))[0]))
    top5 = np.argsort(-probs)[:5]
    # measured: Egyptian cat 0.78, tiger cat 0.10, tabby 0.09, lynx 0.01, then plastic bag
    # (728) at 0.0008: the four most likely classes are cats and hold 97 % of the probability
    assert top5[0] == 285
    assert all(c in CATS for c in top5[:4]), top5
    assert probs[top5[:4]].sum() > 0.95
    assert all(probs[c] < 0.01 for c in top5 if c not in CATS)


def test_class_activation_map_peaks_on_the_cat(backbone, run):
    """The photo (cat head on the left 80 %) pasted into a gray canvas: the Egyptian-cat map of
    the whole canvas peaks inside the cat's part of the pasted photo."""
    canvas = np.full((320, 320, 3), 124, np.uint8)
    photo = cv2.resize(skimage.data.chelsea(), (150, 100), interpolation=cv2.INTER_AREA)
    x0, y0 = 140, 190
    canvas[y0:y0 + 100, x0:x0 + 150] = photo
    feats = run(backbone, canvas[None])[0]  # (10, 10, 1280)
    fc, _ = effnet.class_weights(backbone)
    cam = np.asarray(jnp.dot(feats, fc[285]))
    r, c = np.unravel_index(np.argmax(cam), cam.shape)
    cx, cy = (c + 0.5) * 32, (r + 0.5) * 32
    assert x0 <= cx < x0 + 0.8 * 150 and y0 <= cy < y0 + 100, (cx, cy)
