"""Average Actions: turn several motion-capture takes of one action into one averaged action.

Package layout, in the order data flows:

- ``core``    the numpy pipeline (rotations, BVH, resampling, DTW, DBA, smoothing, measures);
              it never imports ``bpy`` or ``mathutils``.
- ``report``  the offline HTML report written from a result.
- ``blender`` everything that touches ``bpy``: reading actions, baking, operators, panel, renders.
- ``cli``     the batch entry point (numpy only, or inside Blender).

Importing this package does not import ``bpy``; the extension's root ``__init__`` registers
``addon.blender``.
"""
