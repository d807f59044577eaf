"""Render the README's pictures: the sample takes averaged by the core (written as a BVH and
imported like the takes), then the kick frames contact sheet and a comparison turntable of the
average and its time-aligned takes.

    ~/.cache/average-actions/venv-bpy-5.0.1/bin/python tests/render/make_readme_images.py OUT [N]
"""
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE.parents[1]), str(HERE)]

import bpy  # noqa: E402

import render_scenes as scenes  # noqa: E402
from addon.core import average_takes, bvh, takes as core_takes  # noqa: E402
from addon.core.prepare import bone_positions_for_writing  # noqa: E402
from addon.blender.render import runner  # noqa: E402


def main(out, n_takes=4):
    out = Path(out)
    files = scenes.fixed_copies(scenes.sample_files(n_takes), out / "bvh")
    data = [bvh.read_bvh(f) for f in files]
    tk = [core_takes.take_from_bvh(d, Path(f).stem) for d, f in zip(data, files)]
    res = average_takes([t.quats for t in tk], root_positions=[t.root_positions for t in tk],
                        iterations=15)
    avg_path = out / "bvh" / "average.bvh"
    bvh.write_bvh(avg_path, core_takes.bvh_from_average(
        data[0], res.smoothed, bone_positions_for_writing(res, len(data[0].joints))))
    objs = scenes.import_takes([avg_path, *files])
    avg, takes = objs[0], objs[1:]
    print("average", avg.name, "takes", [t.name for t in takes], "frames", res.frames)
    blend = scenes.save(out / "scene.blend")
    common = dict(average_obj=avg, take_objs=takes, paths=res.paths,
                  take_lengths=res.take_lengths, blend_path=blend,
                  progress=lambda f, label: print(f"{f:5.0%} {label}", flush=True))
    r = runner.render(out, kinds="kick-frames", resolution=(480, 360), **common)
    print(r["kick-frames"]["contact_sheet"])
    peak = r["kick-frames"]["picks"]["highest_frame"]
    step = 4
    r = runner.render(out, kinds="turntable", resolution=(640, 360), frame_step=step, **common)
    files = r["turntable"]["files"]
    print(files[min(len(files) - 1, (peak - 1) // step)], r["turntable"]["mp4"])
    r = runner.render(out / "row", kinds="turntable", resolution=(800, 360), layout="row",
                   frame_step=peak - 1, mp4=False, **common)
    print(r["turntable"]["files"][1])


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]) if len(sys.argv) > 2 else 4)
