"""Geometry: the paper's estimators as pure numpy functions of image coordinates.

Camera model (1)-(3), SO(3) helpers, the cross ratio (43), self-calibration (Sec. III) and its maximum-likelihood
refinement, pose from parallels (Sec. IV) and the sensitivity analysis (Sec. VI). Image coordinates in,
geometry out: nothing here renders, reads or writes files, or imports any other layer of the package.
"""
