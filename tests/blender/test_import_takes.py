"""Import Takes builds every take from the core reader's parse, like the batch command: files
Blender's own BVH importer cannot read (a byte-order mark, glued braces, frames split over
lines) import, and average the same way from the panel as from the command line."""
from pathlib import Path

import numpy as np

from tests.data_paths import import_or_require  # noqa: E402

bpy = import_or_require("bpy", "BPY")

from addon.blender import import_ui, read_actions  # noqa: E402
from addon.core.bvh import read_bvh  # noqa: E402
from tests.fixtures.malformed_bvh import tolerated_cases  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
BASE = REPO / "sample_bvh" / "take_00.bvh"


def test_every_tolerated_file_imports_with_the_same_poses(clean, tmp_path):
    paths = []
    for name, data in tolerated_cases(BASE.read_bytes()):
        if name.startswith("same_"):
            p = tmp_path / f"{name}.bvh"
            p.write_bytes(data)
            paths.append(p)
    assert len(paths) >= 5
    made, problems, _note = import_ui.import_takes(bpy.context, [BASE] + paths)
    assert problems == [] and len(made) == len(paths) + 1
    first = read_actions.read_take(made[0], [b.name for b in made[0].data.bones], 24.0)[0]
    for obj in made[1:]:
        got = read_actions.read_take(obj, [b.name for b in obj.data.bones], 24.0)[0]
        np.testing.assert_allclose(np.abs(np.sum(got.quats * first.quats, axis=-1)), 1.0, atol=1e-6)
    assert read_bvh(BASE).n_frames == first.quats.shape[0]


def test_the_panel_shows_the_smoothing_in_frames_at_the_takes_rate(clean, tmp_path):
    from addon.blender import panel
    from tests.fixtures import realdata

    files = realdata.walker_30fps(tmp_path, n=2)
    made, problems, _note = import_ui.import_takes(bpy.context, files)
    assert problems == [] and len(made) == 2
    s = bpy.context.scene.average_actions
    s.window_seconds = 0.1
    assert panel.smoothing_frames_text(s, bpy.context) == "= 3 frames at 30 fps"
    s.window_seconds = 0.0
    assert panel.smoothing_frames_text(s, bpy.context) == "= no smoothing"


def test_the_readers_warnings_reach_the_user_one_line_per_file(clean, tmp_path):
    text = BASE.read_text()
    bad = tmp_path / "zero_frame_time.bvh"
    bad.write_text(text.replace(next(line for line in text.splitlines() if line.startswith("Frame Time")),
                                "Frame Time: 0.0"))
    said = []
    made, problems, _note = import_ui.import_takes(bpy.context, [BASE, bad], warn=said.append)
    assert problems == [] and len(made) == 2
    assert len(said) == 1 and str(bad) in said[0] and "Frame Time" in said[0], said
