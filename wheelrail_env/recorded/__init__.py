"""Estimation from recorded data: read a CSV of yaw rate and lateral acceleration (:mod:`.recording`, whole or
in chunks), run the gain-scheduled bank and IMM over it, offline or sample by sample (:mod:`.estimate`), with a
calibration of the models' peak adhesion (:mod:`.calibration`), and report the result (:mod:`.report`; for a
recording estimated chunk by chunk, :mod:`.running`).

Sits beside the environments, not on them: it imports the physics and estimation layers only.
"""

from .calibration import Calibration, load_calibration
from .estimate import AdhesionEstimator, EstimateSeries, EstimatorConfig, Sample
from .recording import Recording, RecordingStream, iter_recording, read_recording

__all__ = [
    "AdhesionEstimator",
    "Calibration",
    "EstimateSeries",
    "EstimatorConfig",
    "Recording",
    "RecordingStream",
    "Sample",
    "iter_recording",
    "load_calibration",
    "read_recording",
]
