"""Average Actions: the Blender extension's entry point (the work is in ``addon``; ``bpy`` is
imported only when Blender registers the extension, so the package imports without Blender)."""


def register():
    from .addon.blender import registration

    registration.register()


def unregister():
    from .addon.blender import registration

    registration.unregister()
