"""Exceptions of the package: every bad input or degenerate geometry raises one of these, never NaN."""


class StudyError(ValueError):
    """Base class: a one-line message naming the input and what is wrong with it."""


class InputError(StudyError):
    """Malformed input: wrong shape, non-finite numbers, missing fields, too few views."""


class DegenerateGeometryError(StudyError):
    """Geometry the method cannot use: no vanishing point, coincident interpretation planes, ..."""


class RenderError(StudyError):
    """The headless renderer is unavailable or failed."""


class FeatureError(StudyError):
    """A feature (rectangle, corner, tool) could not be found in an image."""
