"""Renders of the average and its takes: kick frames + contact sheet, comparison turntable.

Everything runs in a child process (``runner``) so an engine that cannot start becomes a
``RenderError``. Importing this package does not import ``bpy``.

- ``render(out_dir, kinds=("kick-frames", "turntable"), ...)``: the entry for CLI and panel.
- ``operators``: "Render Kick Frames" and "Render Turntable" (registered by
  ``blender/registration.py``; the panel draws their buttons).
"""
from .runner import KINDS, RenderCancelled, RenderError, render, start_render  # noqa: F401
