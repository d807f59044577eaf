"""Test scenes: BVH takes imported with Blender's importer (run inside a bpy process)."""
from __future__ import annotations

import re
import shutil
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
KARATE = REPO.parent / "shared" / "data" / "karate" / "ShoriunRiu_1" / "mae_geri_right"
SAMPLE_DIR = REPO / "sample_bvh"


def sample_files(n: int = 3) -> list[Path]:
    """The project's sample takes if present, else the karate kicks."""
    files = sorted(SAMPLE_DIR.glob("take_*.bvh")) if SAMPLE_DIR.is_dir() else []
    if len(files) < n:
        files = sorted(KARATE.glob("sample*.bvh"))
    return files[:n]


def fixed_copies(files, tmp: Path, frame_time: float = 0.01) -> list[Path]:
    """Copies with a usable ``Frame Time`` (the karate files say 0.0)."""
    tmp.mkdir(parents=True, exist_ok=True)
    out = []
    for f in files:
        text = Path(f).read_text()
        m = re.search(r"Frame Time:\s*([0-9.eE+-]+)", text)
        if m is None or float(m.group(1)) <= 0:
            text = re.sub(r"Frame Time:\s*\S+", f"Frame Time: {frame_time}", text)
        dst = tmp / Path(f).name
        dst.write_text(text)
        out.append(dst)
    return out


def import_takes(files, scene_fps: bool = False) -> list:
    """Import BVH files into the current (emptied) scene; returns the armature objects.
    ``scene_fps``: the scene's frame rate becomes the files' (else Blender's default)."""
    import addon_utils
    import bpy
    bpy.ops.wm.read_factory_settings(use_empty=True)
    addon_utils.enable("io_anim_bvh", default_set=True)
    objs = []
    for f in files:
        bpy.ops.import_anim.bvh(filepath=str(f), frame_start=1, use_fps_scale=False,
                                update_scene_duration=True, update_scene_fps=scene_fps)
        objs.append(bpy.context.active_object)
    return objs


def save(path: Path) -> Path:
    import bpy
    path.parent.mkdir(parents=True, exist_ok=True)
    bpy.ops.wm.save_as_mainfile(filepath=str(path), check_existing=False)
    return path


def identity_path(n: int):
    import numpy as np
    i = np.arange(n)
    return np.stack([i, i], 1)


def uniform_path(n_avg: int, n_take: int):
    """A monotone path from (0,0) to (n_avg-1, n_avg-1) (resampled indices), not diagonal."""
    import numpy as np
    i = np.arange(n_avg)
    j = np.round((i / max(n_avg - 1, 1)) ** 1.3 * (n_avg - 1)).astype(int)
    return np.stack([i, j], 1)


def walk_files(set_name: str, folder: Path, n: int = 2) -> list[Path]:
    """The first ``n`` takes of a walk fixture (``tests/fixtures/realdata.py``), as the average
    would have them: the 100-joint set's T-pose frame 0 is dropped (the averaging drops pose
    frames by default)."""
    import sys
    if str(REPO) not in sys.path:
        sys.path.insert(0, str(REPO))
    from tests.fixtures import realdata
    files = getattr(realdata, set_name)(folder, n=n)
    if set_name == "skeleton_100_joints_60fps":
        for f in files:
            head, motion = Path(f).read_text().split("MOTION\n")
            lines = motion.splitlines()
            count = int(lines[0].split(":")[1])
            body = [lines[0].replace(str(count), str(count - 1)), lines[1], *lines[3:]]
            Path(f).write_text(head + "MOTION\n" + "\n".join(body) + "\n")
    return files
