"""Chapter 7: stereo LED tracking of a scalpel, registration to the operating table, the
simulated rig, smoothing and pivot calibration. Lengths are in the calibration's unit (mm for
the shipped rig and the simulator)."""
