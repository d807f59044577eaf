"""Renders of the average and its takes (kick frames + contact sheet, comparison turntable), in
a child process (``runner.render``, the entry of the command line and the panel) so that an
engine that cannot start is a ``RenderError``. Importing this package does not import ``bpy``.
"""
from .runner import KINDS, RenderCancelled, RenderError, render, start_render  # noqa: F401
