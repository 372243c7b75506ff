"""jvtrack: visual object tracking and stereo 3D tracking in pure, jit-compiled JAX."""

__version__ = "0.1.0"
