"""Fixtures for the Blender tests (run with the PyPI ``bpy`` module).

Without ``bpy`` every test module here skips itself (``data_paths.import_or_require("bpy",
"BPY")``: a failure with ``AVERAGE_ACTIONS_REQUIRE_BPY=1``), so the
core's environment can run the whole suite; in a bpy environment nothing skips.
"""
import pytest

try:
    import bpy  # noqa: F401
except ImportError:  # the core's environment
    bpy = None


@pytest.fixture(scope="session")
def registered():
    """The extension's classes and scene settings, registered once per process."""
    from addon.blender import registration
    registration.register()
    yield registration


@pytest.fixture
def clean(registered):
    """An empty file for each test."""
    bpy.ops.wm.read_homefile(use_empty=True)
    yield bpy.context


@pytest.fixture
def window(clean):
    """A context override with the window (needed by ``ed.undo``)."""
    wm = bpy.context.window_manager
    if not len(wm.windows):
        pytest.fail("no window in this Blender: undo cannot be exercised")
    win = wm.windows[0]
    area = next((a for a in win.screen.areas if a.type == "VIEW_3D"), None)
    return dict(window=win, screen=win.screen)


def pytest_sessionfinish(session, exitstatus):
    """Leave without Blender's own exit handlers: the bpy module can take minutes (or hang) in
    them after undo or after removing data-blocks, long after every test has finished."""
    if bpy is None:
        return
    import atexit
    import os
    import sys

    def _leave(status=int(exitstatus)):
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(status)

    atexit.register(_leave)
