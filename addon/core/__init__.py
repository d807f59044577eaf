"""The numpy core of Average Actions (no ``bpy``, no ``mathutils``).

The pipeline, one module a stage: ``rotations`` (Euler / axis-angle <-> quaternions),
``bvh`` (read and write BVH files), ``takes`` (BVH <-> takes as arrays), ``resample``
(nearest-neighbour to the longest take), ``dtw`` (batched DTW), ``markley`` (quaternion
averaging), ``dba`` (DTW barycenter averaging), ``smoothing`` (Gaussian Markley smoothing),
``measures`` (normalized DTW distances) and ``pipeline`` (:func:`average_takes`, all of it).
``options`` declares every setting once, ``progress`` the progress events every stage emits,
``engine`` how alignments run (backend, threads, memory, cancellation), ``medoid`` the start.
"""

from .dtw import Cancelled
from .options import AverageOptions, OptionError, RenderOptions
from .pipeline import AverageResult, average_takes
from .progress import ProgressEvent

__all__ = ["AverageOptions", "AverageResult", "Cancelled", "OptionError", "ProgressEvent",
           "RenderOptions", "average_takes"]
