"""Register and unregister every class of the extension.

Other modules of ``addon.blender`` join by being listed in ``MODULES``: each has ``CLASSES``
(registered in order) and may have ``register()`` / ``unregister()`` for anything else.
"""
import importlib

import bpy
from bpy.app.handlers import persistent

from . import operators, panel, properties, report_ops

MODULES = [properties, operators, panel, report_ops]
# Optional sub-packages registered when present (each with CLASSES and/or register()).
OPTIONAL = ["render"]


def _optional_modules():
    mods = []
    for name in OPTIONAL:
        try:
            mod = importlib.import_module(f".{name}", __package__)
        except ModuleNotFoundError as exc:
            if exc.name != f"{__package__}.{name}":
                raise
            continue
        mods.append(mod)
    return mods


_registered = []


@persistent
def _forget_run(*_args):
    operators._set_current_run(None)


def register():
    if _registered:
        return
    mods = MODULES + _optional_modules()
    for mod in mods:
        for cls in getattr(mod, "CLASSES", ()):
            bpy.utils.register_class(cls)
        if mod is properties:
            properties.register_props()
        elif hasattr(mod, "register"):
            mod.register()
        _registered.append(mod)
    bpy.app.handlers.load_pre.append(_forget_run)


def unregister():
    if _forget_run in bpy.app.handlers.load_pre:
        bpy.app.handlers.load_pre.remove(_forget_run)
    while _registered:
        mod = _registered.pop()
        if mod is properties:
            properties.unregister_props()
        elif hasattr(mod, "unregister"):
            mod.unregister()
        for cls in reversed(getattr(mod, "CLASSES", ())):
            bpy.utils.unregister_class(cls)


def is_registered():
    return bool(_registered)
