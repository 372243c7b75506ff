"""Training of the concept tracker's localization network (dissertation 6.4, 6.6).

:mod:`~jvtrack.training.sampler` draws the training windows (Laplace shift and scale),
:mod:`~jvtrack.training.dataset` turns sequences into cached training samples (crops and heat
maps), :mod:`~jvtrack.training.loop` is the optax loop with checkpoints, validation and a
loss-curve plot (``jvtrack train-localizer``).
"""
