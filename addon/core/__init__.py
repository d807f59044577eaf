"""The numpy core of Average Actions (no ``bpy``, no ``mathutils``).

The pipeline, one module a stage: ``rotations`` (Euler / axis-angle <-> quaternions),
``bvh`` (read and write BVH files), ``takes`` (BVH <-> takes as arrays), ``resample``
(nearest-neighbour to the longest take), ``dtw`` (batched DTW), ``markley`` (quaternion
averaging), ``dba`` (DTW barycenter averaging), ``smoothing`` (Gaussian Markley smoothing),
``measures`` (normalized DTW distances) and ``pipeline`` (:func:`average_takes`, all of it).
"""

from .dtw import Cancelled
from .pipeline import AverageResult, average_takes

__all__ = ["AverageResult", "Cancelled", "average_takes"]
