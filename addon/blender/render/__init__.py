"""Renders of the average and its takes in a child process (``runner.render``); importing this
package does not import ``bpy``."""
from .runner import KINDS, RenderCancelled, RenderError, render, start_render  # noqa: F401
