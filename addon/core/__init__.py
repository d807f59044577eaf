"""The numpy core of Average Actions (no ``bpy``, no ``mathutils``); one module a stage, listed
in ``docs/DEVELOPING.md``; :func:`average_takes` runs all of them."""

from .dtw import Cancelled
from .options import AverageOptions, OptionError, RenderOptions
from .pipeline import AverageResult, average_takes
from .progress import ProgressEvent

__all__ = ["AverageOptions", "AverageResult", "Cancelled", "OptionError", "ProgressEvent",
           "RenderOptions", "average_takes"]
