"""Camera models, calibration, triangulation and bundle adjustment (``jvtrack.calibration``)."""
