"""Training of the concept tracker's localization networks (dissertation 6.4, 6.6).

The regression localizer: :mod:`~jvtrack.training.sampler` draws the training windows (Laplace
shift and scale), :mod:`~jvtrack.training.dataset` turns sequences into cached training samples
(crops and heat maps), :mod:`~jvtrack.training.loop` is the optax loop with checkpoints,
validation and a loss-curve plot (``jvtrack train-localizer``). The Siamese head:
:mod:`~jvtrack.training.pairs` caches the frozen stride-16 maps of exemplar / search pairs,
:mod:`~jvtrack.training.siamese` trains the head on them through the same loop
(``jvtrack train-localizer --kind siamese``).
"""
