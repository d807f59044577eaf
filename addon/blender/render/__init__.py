"""Renders of the average and its takes: kick frames + contact sheet, comparison turntable.

Everything runs in a child process (``runner``) so an engine that cannot start becomes a
``RenderError``. Importing this package does not import ``bpy``.

- ``render(out_dir, kinds=("kick-frames", "turntable"), ...)``: the entry for CLI and panel.
- ``operators``: "Render Kick Frames" and "Render Turntable" (registered by
  ``blender/registration.py``; the panel draws their buttons).
"""
from .runner import KINDS, RenderCancelled, RenderError, render_in_child  # noqa: F401


def render(*args, **kwargs):
    from .api import render as _render
    return _render(*args, **kwargs)


def start_render(*args, **kwargs):
    from .api import start_render as _start
    return _start(*args, **kwargs)
