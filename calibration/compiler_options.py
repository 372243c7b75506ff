"""The XLA options the calibration and bundle-adjustment solvers compile with.

XLA:CPU's newer fusion emitters (jaxlib 0.10's default) compile these float64 solver programs
(hundreds of small fusions: projections, their Jacobians, Cholesky factorizations inside a
``while_loop``) more slowly than its legacy emitters, and the programs run no faster
(``python benchmarks/calibration_vs_opencv.py`` and ``python
benchmarks/bundle_adjustment_vs_ceres.py`` print both; decision record: "Calibration: Ceres'
trust-region LM instead of jaxopt's, blocks per view, legacy XLA emitters"). So ``jit``
compiles with ``xla_cpu_use_fusion_emitters=False``
wherever this XLA knows the option (other backends ignore it), and with no extra option where it
does not. The trackers keep XLA's defaults.
"""
from __future__ import annotations

import functools

import jax

FAST_COMPILE = {"xla_cpu_use_fusion_emitters": False}


@functools.cache
def options() -> dict:
    """``FAST_COMPILE`` if this jax/XLA accepts it (probed once on a trivial program), else {}."""
    try:
        jax.jit(lambda x: x + 1, compiler_options=FAST_COMPILE).lower(1.0).compile()
    except jax.errors.JaxRuntimeError:
        return {}
    return dict(FAST_COMPILE)


class _Jitted:
    """``jax.jit(fn, **jit_options, compiler_options=options())``, built on first use (the probe
    needs a backend; importing a module must not start one). Called on traced values (inside
    another ``jit``, ``vmap`` or ``grad``) it is the plain ``jax.jit(fn, **jit_options)``: jax
    takes compiler options only on the outermost jit, whose compile decides anyway."""

    def __init__(self, fn, jit_options):
        self._fn, self._jit_options, self._jitted = fn, jit_options, None
        self._nested = jax.jit(fn, **jit_options)
        functools.update_wrapper(self, fn)

    def _get(self):
        if self._jitted is None:
            self._jitted = jax.jit(self._fn, compiler_options=options(), **self._jit_options)
        return self._jitted

    def __call__(self, *args, **kwargs):
        leaves = jax.tree_util.tree_leaves((args, kwargs))
        if any(isinstance(leaf, jax.core.Tracer) for leaf in leaves):
            return self._nested(*args, **kwargs)
        return self._get()(*args, **kwargs)

    def __getattr__(self, name):  # lower, eval_shape, _cache_size ... of the jitted function
        if name.startswith("__") or name in ("_fn", "_jit_options", "_jitted", "_nested"):
            raise AttributeError(name)
        return getattr(self._get(), name)


def jit(**jit_options):
    """Decorator ``@jit(static_argnames=...)``: ``jax.jit`` with ``options()`` (module
    docstring); ``jit_options`` as for ``jax.jit``."""
    def decorate(fn):
        return _Jitted(fn, jit_options)
    return decorate
