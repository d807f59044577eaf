"""Register every module's ``CLASSES`` (in order) and its ``register()``, if any; the panel and
the menus come last (they draw the others' operators)."""
import bpy
from bpy.app.handlers import persistent

from . import compare_ui, import_ui, operators, panel, properties, report_ui
from .render import operators as render_operators

MODULES = [properties, operators, report_ui, compare_ui, import_ui, render_operators, panel]

_registered = []


@persistent
def _forget_run(*_args):
    operators.current_run = None


def register():
    if _registered:
        return
    for mod in MODULES:
        for cls in getattr(mod, "CLASSES", ()):
            bpy.utils.register_class(cls)
        if hasattr(mod, "register"):
            mod.register()
        _registered.append(mod)
    bpy.app.handlers.load_pre.append(_forget_run)


def unregister():
    if _forget_run in bpy.app.handlers.load_pre:
        bpy.app.handlers.load_pre.remove(_forget_run)
    while _registered:
        mod = _registered.pop()
        if hasattr(mod, "unregister"):
            mod.unregister()
        for cls in reversed(getattr(mod, "CLASSES", ())):
            bpy.utils.unregister_class(cls)
