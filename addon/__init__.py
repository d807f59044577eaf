"""Average Actions: turn several motion-capture takes of one action into one averaged action.

``core`` is the numpy pipeline (never ``bpy``), ``report`` the HTML report, ``blender`` everything
touching ``bpy``, ``cli`` the batch entry point (layout: docs/DEVELOPING.md). Importing this
package does not import ``bpy``; the extension's root ``__init__`` registers ``addon.blender``.
"""
