"""Reference reproduction of Xu, Li, Shen, Tan, "New Pose-Detection Method for Self-Calibrated
Cameras Based on Parallel Lines and Its Application in Visual Control System", IEEE TSMC-B 36(5), 2006.

Conventions (paper Sec. II): camera frame with z along the optical axis into the scene, x to the right,
y down; ``aRb`` maps vectors written in frame b into frame a; lengths in millimetres.
"""
from study.errors import DegenerateGeometryError, InputError, StudyError

__version__ = "0.1.0"
__all__ = ["StudyError", "InputError", "DegenerateGeometryError", "__version__"]
