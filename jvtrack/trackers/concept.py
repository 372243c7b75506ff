"""The chapter-6 deep concept tracker: an ImageNet concept of the target, its heat map, and a
Siamese localization network.

Per frame, on one search window twice the previous box (6.5):

1. **Features.** The window is resampled to ``config.backbone_size`` pixels and goes through
   EfficientNet-Lite0 (:mod:`jvtrack.networks.efficientnet`; GoogLeNet in the dissertation) to
   its last feature map ``M`` (h, w, 1280), h = backbone_size / 32, and, from the same pass, the
   stride-16 map of block ``MID_BLOCK`` (2h, 2w, 112).
2. **Heat map (6.3).** ``H = max(M . concept, 0)``.
3. **Localizer (6.4), ``config.localizer``.** A Siamese network of the first frame's target
   window and the search window gives the box in the search window. ``"correlation"``: both
   windows go through the same frozen backbone to its stride-16 map; the target window's box
   cells are the template, its normalized cross-correlation with the search map
   gives the center and the best of three sizes (:mod:`jvtrack.networks.correlation`, SiamFC's
   reading; ``config.scales`` and ``config.scale_fit`` try more sizes or read a continuous size
   change from a parabola through the peaks, decision record 52). ``"siamese"``: the same, on
   maps the trained adjust head (:mod:`jvtrack.networks.siamese`, ``jvtrack train-localizer
   --kind siamese``) maps from the stride-16 map of both windows (SiamFC's adjust layer, a
   logistic loss on the response). ``"fused"`` (the default): the same, on the stride-16 map
   and the trained head's map side by side (:func:`jvtrack.networks.siamese.fused`), so the
   response adds the untrained and the trained features' products (decision record 56).
   ``"regression"``: the trained GOTURN-like network (:mod:`jvtrack.networks.localizer`,
   ``jvtrack train-localizer``) regresses the box from the two windows' RGB and heat maps at
   48 x 48.
4. **Heat map and network together (6.4: "the use of concept alone is not adequate ... we use
   both").** Reading chosen: the new center is the mean of the localizer's center and the heat
   map's center of mass (:func:`jvtrack.networks.class_activation.mass_center`), each with the same
   weight; the new size follows the localizer's at the (6.7) blending rate,
   ``size = b * old + (1 - b) * localizer`` with ``b = params.size_rate`` (0.5, the chapter's
   a) (:func:`correlated`, :func:`combined`). Why a correlating localizer is the default (the
   trained regression localizer is no better than not moving the box, and its size drifts):
   decision records "The concept tracker's gate and box: heat map and localizer together
   (jvtrack.trackers.concept)" and "The concept tracker's localizer: Siamese correlation of the
   backbone's features (jvtrack.networks.correlation)"; why the fused one: decision record
   56.
5. **Quality (6.5, 6.3.3).** ``score`` is the rescaled (6.4) score of the concept's heat map for
   the new box (:func:`jvtrack.networks.class_activation.quality`). Reading chosen for the gate:
   "the predict scores are proportional to initial scores ... we can use the initial score to
   estimate the prediction ability of the heat map" (6.3.3), so the threshold is relative to the
   first frame's quality ``q0`` (``state.first_quality``): a frame is ``lost`` when
   ``score < params.quality_threshold * q0``; the box stays where it was, the concept is kept.
   (Read as an absolute threshold, 0.3 lies above the true box's own score on many frames, and
   above ``q0`` itself on some sequences, with this backbone's 6 x 6 maps: the box froze and
   the targets walked away; decision record "The concept tracker's gate and box: heat map and
   localizer together (jvtrack.trackers.concept)".)
6. **Concept update (6.7).** Otherwise the concept of the new box on this frame's features
   (the first frame's top-n classes, coefficients from this window) is blended in:
   ``concept = a * old + (1 - a) * current`` with ``a = params.update_rate``. With a
   correlating localizer the template is blended the same way on those frames, ``template = r *
   old + (1 - r) * cells``, ``cells`` the search map's cells under the new box resampled to the
   template's size (:func:`jvtrack.networks.correlation.box_template`), ``r =
   params.template_rate`` (default 1: frozen, SiamFC's first-frame template; decision record
   "Template updates under the quality gate").

Init: the first window's classifier logits give the top ``config.n`` classes (n = 100, 6.3.3);
their FC rows combine into the target's concept (6.2.2, :func:`jvtrack.networks.class_activation.
target_concept`). The dissertation classifies a crop 1.6x the box; here the concept comes from
the same 2x window the tracker searches, so (6.5)'s "uniform map scores -0.5" holds for the
concept's own window too.

Network weights come in ``weights`` (:class:`ConceptWeights`, :func:`load_weights`), never in
``params`` (a sweep broadcasts every params field).
"""
from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp

from jvtrack.kernels import boxes, crops
from jvtrack.networks import class_activation, correlation, efficientnet, localizer, siamese
from jvtrack.networks import weights as weight_files
from jvtrack.trackers import trackability as trackability_check
from jvtrack.trackers.driver import LOST, TRACKED, Tracker, params_from

LOCALIZER_FILE = Path(weight_files.__file__).parent / "weights" / "localizer.npz"
SIAMESE_FILE = Path(weight_files.__file__).parent / "weights" / "siamese.npz"
# sha256 of SIAMESE_FILE, checked when it is loaded; the command that made it: decision record
# "The trained Siamese localizer" (docs/decisions/38-siamese-localizer.md)
SIAMESE_SHA256 = "5403d37358e4fe366ca6a63266ee929c88b48d1de91a58b860f93d8cfa5ad197"
MIN_SIDE = 4.0  # px, smallest box side the tracker reports
LOCALIZERS = ("correlation", "regression", "siamese", "fused")
CORRELATING = ("correlation", "siamese", "fused")  # the localizers of the correlation path
TRAINED_HEAD = ("siamese", "fused")  # the localizers that read the Siamese head


@dataclasses.dataclass(frozen=True)
class ConceptConfig:
    """Static configuration (shapes and code paths)."""

    n: int = 100  # top classes combined into the target concept (6.3.3)
    backbone_size: int = 192  # px, side of the window fed to the backbone (multiple of 64)
    context: float = 2.0  # window side / box side (6.3.3, 6.5)
    # 6.4's network: "correlation", the trained "siamese" head on its maps, "fused" (both), or
    # "regression"
    localizer: str = "fused"
    # correlating localizers: the sizes tried each frame (odd), params.scale_step ** e for
    # e = -(scales // 2) .. scales // 2, and how the size change is read from their peaks:
    # "best" (SiamFC's) or "parabola" (continuous, in log scale; decision record 52)
    scales: int = 3
    scale_fit: str = "best"

    def __post_init__(self):
        if not 1 <= self.n <= efficientnet.CLASSES or self.backbone_size % 64 \
                or self.backbone_size < 64 or self.context <= 1 \
                or self.localizer not in LOCALIZERS or self.scales < 3 or self.scales % 2 == 0 \
                or self.scale_fit not in correlation.SCALE_FITS:
            raise ValueError(f"ConceptConfig: invalid {self} (localizer one of {LOCALIZERS}, "
                             f"scales odd and >= 3, scale_fit one of {correlation.SCALE_FITS})")

    @property
    def heat_hw(self) -> tuple[int, int]:
        """Shape of the heat maps."""
        side = self.backbone_size // efficientnet.STRIDE
        return side, side


class ConceptParams(NamedTuple):
    """Numeric parameters (each a () float32 array; a leading axis sweeps them with vmap)."""

    update_rate: jax.Array  # a of (6.7): the old concept's share
    quality_threshold: jax.Array  # Lambda of 6.5: below it the box and the concept are kept
    max_scale_change: jax.Array  # regression: largest relative size change per frame
    size_rate: jax.Array  # the old box size's share when the localizer's size is blended in
    window_influence: jax.Array  # correlation: weight of the cosine window on the response
    scale_step: jax.Array  # correlation: the size change tried each frame (and its inverse)
    scale_penalty: jax.Array  # correlation: factor on a size change's response peak
    # correlation: the old template's share in its blend with the new box's cells, on frames
    # the gate accepts (1: the first frame's template, frozen)
    template_rate: jax.Array


def default_params(**overrides) -> ConceptParams:
    """The dissertation's a = 0.5 and threshold 0.3 (6.6.1, the threshold relative to the first
    frame's quality); the localizer's size blended in at the rate a = 0.5 of 6.7. Correlation:
    SiamFC's published window influence 0.176, scale step 1.0375 and penalty 0.9745 (Bertinetto
    et al. 2016, not fitted here); the template frozen (SiamFC's; ``template_rate=0.5`` blends it
    as 6.7 blends the concept, measured in decision record 42). Regression: size change within
    +-0.4 per frame (the range the localizer is trained on, 6.4)."""
    values = dict(update_rate=0.5, quality_threshold=0.3, max_scale_change=0.4, size_rate=0.5,
                  window_influence=0.176, scale_step=1.0375, scale_penalty=0.9745,
                  template_rate=1.0)
    return params_from(ConceptParams, values, overrides)


PAPER = ConceptConfig()
DEFAULT = PAPER


class ConceptWeights(NamedTuple):
    """Network weights (not swept)."""

    backbone: dict  # EfficientNet-Lite0 flax params (batch norm folded)
    localizer: dict  # regression localization network flax params
    siamese: dict  # the Siamese head's params (jvtrack.networks.siamese)


def load_weights(*, localizer_path=None, backbone_path=None, siamese_path=None) -> ConceptWeights:
    """The pretrained backbone and the shipped (or given) regression localizer and Siamese head;
    the shipped head is checked against :data:`SIAMESE_SHA256`.

    Raises:
      WeightsError: a file is missing, truncated or of another architecture, or the shipped head
        is not the recorded one (naming it).
    """
    path = LOCALIZER_FILE if localizer_path is None else localizer_path
    head = SIAMESE_FILE if siamese_path is None else siamese_path
    if siamese_path is None:
        weight_files.check_sha256(head, SIAMESE_SHA256)
    return ConceptWeights(weight_files.load_backbone(path=backbone_path),
                          weight_files.load_tree(path, localizer.shapes()),
                          weight_files.load_tree(head, siamese.shapes()))


class ConceptState(NamedTuple):
    """Tracker state."""

    box: jax.Array  # (4,) float32 [x, y, w, h] image px
    concept: jax.Array  # (1280,) float32 the target concept (FC weight vector)
    classes: jax.Array  # (n,) int32 the first window's top-n classes
    target: jax.Array  # (576,) float32 regression localizer's embedding of the first window
    # (h/2, w/2, 112) float32 correlation template: the first box's cells of the tower map,
    # blended with later boxes' cells at params.template_rate
    template: jax.Array
    quality: jax.Array  # () float32 quality of the last accepted frame
    first_quality: jax.Array  # () float32 q0: the first concept's quality on its own window


class ConceptOutput(NamedTuple):
    """Per-frame output."""

    box: jax.Array  # (4,) float32 [x, y, w, h] image px
    score: jax.Array  # () float32 heat-map quality (6.4 rescaled by 6.5) of the new box
    lost: jax.Array  # () bool score below threshold * q0: box and concept kept
    status: jax.Array  # () int32 TRACKED or LOST


class Window(NamedTuple):
    """What the networks see of one window."""

    feats: jax.Array  # (h, w, 1280) float32 last feature map
    mid: jax.Array  # (2h, 2w, 112) float32 the backbone's stride-16 map
    rgb: jax.Array  # (SIZE, SIZE, 3) float32 [0, 255] the localizer's resampling of the window


def window_box(box, config: ConceptConfig):
    """(4,) image box of the window ``config.context`` times ``box`` about its center."""
    return boxes.scale(box, config.context)


def to_fractions(box, wbox):
    """Image box (4,) -> ``[u0, v0, u1, v1]`` in fractions of the window ``wbox``."""
    b = boxes.to_window(box, wbox, out_hw=(1, 1))
    return jnp.concatenate([b[:2], b[:2] + b[2:]])


def from_fractions(rect, wbox):
    """``[u0, v0, u1, v1]`` window fractions -> (4,) image box."""
    rect = jnp.asarray(rect, jnp.float32)
    return boxes.to_image(jnp.concatenate([rect[:2], rect[2:] - rect[:2]]), wbox, out_hw=(1, 1))


def window_crops(frame, wbox, image_hw, config: ConceptConfig):
    """The window ``wbox`` (4,) of ``frame`` (H, W, 3) uint8 resampled (bilinear) for the
    backbone (S, S, 3) and for the localizer (SIZE, SIZE, 3), float32 [0, 255]."""
    s = config.backbone_size
    big, _ = crops.crop_resize(frame, wbox, out_hw=(s, s), image_hw=image_hw)
    small, _ = crops.crop_resize(frame, wbox, out_hw=(localizer.SIZE,) * 2, image_hw=image_hw)
    return big, small


def observe(frame, wbox, image_hw, backbone, config: ConceptConfig) -> Window:
    """Features and localizer RGB of the window ``wbox`` (4,) of ``frame`` (H, W, 3) uint8."""
    big, small = window_crops(frame, wbox, image_hw, config)
    feats, mid = efficientnet.features_and_mid(backbone, big[None])
    return Window(feats[0], mid[0], small)


def heat_input(heat):
    """A heat map (h, w) >= 0 -> the localizer's (SIZE, SIZE) channel in [0, 1] (divided by its
    maximum, bilinear resize)."""
    heat = heat / (heat.max() + class_activation.EPS)
    return jax.image.resize(heat, (localizer.SIZE, localizer.SIZE), "linear")


def localizer_input(win: Window, heat):
    """(SIZE, SIZE, 4) localizer input of a window and its heat map (h, w) >= 0."""
    return localizer.window_input(win.rgb, heat_input(heat))


def first_concept(feats, backbone, config: ConceptConfig):
    """``(concept (1280,), classes (n,) int32)`` of a window twice the target box, from its last
    feature map (h, w, 1280)."""
    logits = efficientnet.classify(backbone, feats[None])[0]
    classes = class_activation.top_classes(logits, config.n)
    fc, _ = efficientnet.class_weights(backbone)
    rect = jnp.asarray(localizer.CENTERED, jnp.float32)
    concept, _ = class_activation.target_concept(feats, fc[classes], rect)
    return concept, classes


def init(frame, box, image_hw, *, config: ConceptConfig, params: ConceptParams,
         weights: ConceptWeights) -> ConceptState:
    """The target's concept and the localizer embedding of its window (frame (H, W, 3) uint8,
    box (4,) float32)."""
    box = jnp.asarray(box, jnp.float32)
    win = observe(frame, window_box(box, config), image_hw, weights.backbone, config)
    concept, classes = first_concept(win.feats, weights.backbone, config)
    heat = class_activation.heat_map(win.feats, concept)
    target = localizer.embed(weights.localizer, localizer_input(win, heat)[None],
                             weights.backbone)[0]
    q = class_activation.heat_quality(heat, jnp.asarray(localizer.CENTERED, jnp.float32))
    templ = correlation.template(tower_map(win.mid, weights, config))
    return ConceptState(box, concept, classes, target, templ, q, q)


def tower_map(mid, weights: ConceptWeights, config: ConceptConfig):
    """The map (2h, 2w, C) the correlation reads: the backbone's stride-16 map ``mid`` (C = 112)
    as it is, or, with ``config.localizer == "siamese"``, adjusted by the trained head
    (:func:`jvtrack.networks.siamese.adjust`), or, with ``"fused"``, both side by side (C =
    224, :func:`jvtrack.networks.siamese.fused`)."""
    if config.localizer == "fused":
        return siamese.fused(weights.siamese, mid)
    return siamese.adjust(weights.siamese, mid) if config.localizer == "siamese" else mid


def correlated(win: Window, heat, template, params: ConceptParams, config: ConceptConfig):
    """The new box ``[u0, v0, u1, v1]`` (window fractions) from the correlation localizer and the
    heat map (h, w) >= 0: center the mean of the response's peak and the heat map's center of
    mass (6.4: "we use both"); half sides ``0.25 * (b + (1 - b) * s)``, ``s`` the size change
    read from ``config.scales`` tried sizes as ``config.scale_fit`` says (the best of three by
    default; :func:`jvtrack.networks.correlation.scale_change`), ``b = params.size_rate``."""
    resp = correlation.response(win.mid, template)
    c = 0.5 * (correlation.peak(resp, window_influence=params.window_influence)
               + class_activation.mass_center(heat))
    s = correlation.scale_change(win.mid, template, resp, step=params.scale_step,
                                 penalty=params.scale_penalty, scales=config.scales,
                                 fit=config.scale_fit)
    b = params.size_rate
    half = jnp.full((2,), 0.25 * (b + (1.0 - b) * s), jnp.float32)
    return jnp.concatenate([c - half, c + half])


def combined(rect, heat, params: ConceptParams):
    """The new box ``[u0, v0, u1, v1]`` (window fractions) from the localizer's ``rect`` (4,)
    and the heat map (h, w) >= 0: center the mean of the rect's center and the heat map's center
    of mass; half sides ``b * 0.25 + (1 - b) * rect's`` (0.25: the previous box, as the window
    is twice it; ``b = params.size_rate``), within (1 +- ``params.max_scale_change``) x 0.25."""
    c = 0.5 * ((rect[:2] + rect[2:]) / 2.0 + class_activation.mass_center(heat))
    b, limit = params.size_rate, params.max_scale_change
    half = b * 0.25 + (1.0 - b) * (rect[2:] - rect[:2]) / 2.0
    half = jnp.clip(half, 0.25 * (1 - limit), 0.25 * (1 + limit))
    return jnp.concatenate([c - half, c + half])


def _clamped(box, image_hw):
    """Box with sides >= MIN_SIDE and its center inside the image."""
    hw = jnp.asarray(image_hw, jnp.float32)
    size = jnp.maximum(box[2:], MIN_SIDE)
    c = jnp.clip(boxes.center(box), 0.0, hw[::-1] - 1.0)
    return boxes.from_center(c, size)


def step(state: ConceptState, frame, image_hw, *, config: ConceptConfig, params: ConceptParams,
         weights: ConceptWeights):
    """One frame (H, W, 3) uint8: returns ``(state, ConceptOutput)``."""
    wbox = window_box(state.box, config)
    win = observe(frame, wbox, image_hw, weights.backbone, config)
    heat = class_activation.heat_map(win.feats, state.concept)
    correlating = config.localizer in CORRELATING
    if correlating:
        mapped = tower_map(win.mid, weights, config)
        rect = correlated(win._replace(mid=mapped), heat, state.template, params, config)
    else:
        search = localizer.embed(weights.localizer, localizer_input(win, heat)[None],
                                 weights.backbone)
        rect = localizer.regress(weights.localizer, state.target[None], search)[0]
        rect = combined(rect, heat, params)
    q = class_activation.heat_quality(heat, rect)
    ok = q >= params.quality_threshold * state.first_quality
    fc, _ = efficientnet.class_weights(weights.backbone)
    current, _ = class_activation.target_concept(win.feats, fc[state.classes], rect)
    a = params.update_rate
    box = jnp.where(ok, _clamped(from_fractions(rect, wbox), image_hw), state.box)
    concept = jnp.where(ok, a * state.concept + (1 - a) * current, state.concept)
    template = state.template
    if correlating:  # the template blended as the concept, on the frames the gate trusts
        r = params.template_rate
        cells = correlation.box_template(mapped, rect, template.shape[:2])
        template = jnp.where(ok, r * template + (1 - r) * cells, template)
    new = state._replace(box=box, concept=concept, template=template,
                         quality=jnp.where(ok, q, state.quality))
    status = jnp.where(ok, TRACKED, LOST).astype(jnp.int32)
    return new, ConceptOutput(box, q, ~ok, status)


def trackability(frame, box, image_hw, *, config: ConceptConfig, params: ConceptParams,
                 weights: ConceptWeights) -> trackability_check.Trackability:
    """The first concept's quality on its own window (6.3.3: "the predict scores are
    proportional to initial scores ... we can use the initial score to estimate the prediction
    ability of the heat map"), under the shared thresholds (0.5 tracked, 0.2 may be tracked)."""
    state = init(frame, box, image_hw, config=config, params=params, weights=weights)
    return trackability_check.from_score(state.quality)


TRACKER = Tracker(name="concept", init=init, step=step, default_config=DEFAULT,
                  default_params=default_params, trackability=trackability,
                  load_weights=load_weights)
