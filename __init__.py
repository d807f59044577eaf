"""Average Actions: Blender extension entry point.

Blender loads this package from the installed extension and calls ``register``; all the work is
in ``addon`` (``addon.core`` is pure numpy, ``addon.blender`` holds the operators and the panel).
``bpy`` is imported only when Blender registers the extension, so the package can be imported
(by test collection, for instance) without Blender.
"""


def register():
    from .addon.blender import registration

    registration.register()


def unregister():
    from .addon.blender import registration

    registration.unregister()
