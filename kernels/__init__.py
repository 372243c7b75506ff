"""Pure array -> array kernels shared by the trackers (installed as ``jvtrack.kernels``)."""
