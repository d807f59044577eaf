"""Reduced keys against every frame and against Blender's Decimate, measured in Blender.

Per group (the walk fixtures of tests/fixtures/realdata.py, then every karate group) the takes
are imported (Import Takes), averaged once with the default settings and baked twice: every
frame, and Keys: Reduced (--key-error-deg 0.5, --key-error-cm 0.5). Then a copy of the
every-frame action goes through the Graph Editor's Decimate in error mode
(``graph.decimate(mode="ERROR")``), its margin searched (bisection in log space) for the most
keys removed with its largest error at most ours. Keys are keyframe points summed over the
action's F-curves (as Blender counts them); errors are the largest angle in degrees between
the every-frame rotation and the other action's, and the largest location distance, over every
frame and bone, both from Blender's own ``fcurve.evaluate``.

Runs the real Blender 4.3 of the chroot (tools/chroot_blender.sh) with a window on Xvfb (the
operator needs a Graph Editor area). Usage (root, for the chroot):

    python benchmarks/bench_keys.py [--groups N] [--only NAME ...] [--steps N] [--no-decimate]
"""
import argparse
import json
import os
import shutil
import subprocess
import sys
import uuid
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
from tests.fixtures import realdata  # noqa: E402

CACHE = Path(os.environ.get("AVERAGE_ACTIONS_CACHE", Path.home() / ".cache" / "average-actions"))
CHROOT = Path(os.environ.get("AVERAGE_ACTIONS_CHROOT", CACHE / "trixie"))
DATA = Path(os.environ.get("AVERAGE_ACTIONS_DATA", REPO.parent / "shared" / "data" / "karate"))

INNER = r'''
import json, os, sys, traceback
import numpy as np
import bpy
WORK = os.environ["AA_WORK"]
sys.path[:0] = [WORK]
import ext
ext.register()
from ext.addon.blender import action_compat, import_ui, run
from ext.addon.core import keys
from ext.addon.core.options import AverageOptions
from ext.addon.core.prepare import average_recordings

PROPS = {"QUATERNION": ("rotation_quaternion", 4), "AXIS_ANGLE": ("rotation_axis_angle", 4)}
cfg = json.load(open(os.path.join(WORK, "groups.json")))

def bone_values(obj, pb, frames):
    curves = action_compat.fcurve_map(obj)
    prop, n = PROPS.get(pb.rotation_mode, ("rotation_euler", 3))
    rot = [curves.get((pb.path_from_id(prop), i)) for i in range(n)]
    loc = [curves.get((pb.path_from_id("location"), i)) for i in range(3)]
    ev = lambda fcs, rest: np.array([[fc.evaluate(f) if fc else r for fc, r in zip(fcs, rest)] for f in frames])
    r = ev(rot, list(getattr(pb, prop))) if any(rot) else None
    l = ev(loc, list(pb.location)) if any(loc) else None
    return r, l

def frames_of(obj):
    fc = next(iter(action_compat.iter_fcurves(obj)))
    return [k.co[0] for k in fc.keyframe_points]

def errors(every, other, frames):
    deg = dist = 0.0
    for pb in every.pose.bones:
        r0, l0 = bone_values(every, pb, frames)
        r1, l1 = bone_values(other, other.pose.bones[pb.name], frames)
        if r0 is not None:
            deg = max(deg, float(keys.angle_deg(keys.rotation_quats(r0, pb.rotation_mode),
                                                keys.rotation_quats(r1, pb.rotation_mode)).max()))
        if l0 is not None:
            dist = max(dist, float(np.linalg.norm(l0 - l1, axis=1).max()))
    return deg, dist

def graph_area():
    win = bpy.context.window_manager.windows[0]
    area = max(win.screen.areas, key=lambda a: a.width * a.height)
    area.type = "GRAPH_EDITOR"
    region = next(r for r in area.regions if r.type == "WINDOW")
    return dict(window=win, screen=win.screen, area=area, region=region)

def decimated(every, margin, ov):
    act = action_compat.active_action(every).copy()
    obj = every.copy()
    obj.data = every.data
    bpy.context.scene.collection.objects.link(obj)
    obj.animation_data.action = act
    for o in bpy.context.view_layer.objects:
        o.select_set(o == obj)
    bpy.context.view_layer.objects.active = obj
    for b in obj.data.bones:
        b.select = True
    space = ov["area"].spaces.active
    space.dopesheet.show_only_selected = True
    space.dopesheet.show_hidden = False
    for fc in action_compat.iter_fcurves(obj):
        fc.select, fc.hide = True, False
        for k in fc.keyframe_points:
            k.select_control_point = k.select_left_handle = k.select_right_handle = True
    with bpy.context.temp_override(**ov):
        bpy.ops.anim.channels_expand(all=True)
        bpy.ops.graph.decimate(mode="ERROR", remove_error_margin=margin)
    return obj

def remove(obj):
    act = action_compat.active_action(obj)
    bpy.data.objects.remove(obj)
    if act is not None:
        bpy.data.actions.remove(act)

rows = []

def view_override():
    win = bpy.context.window_manager.windows[0]
    view = next(a for a in win.screen.areas if a.type == "VIEW_3D")
    return dict(window=win, screen=win.screen, area=view,
                region=next(r for r in view.regions if r.type == "WINDOW"))

def group(g):
    with bpy.context.temp_override(**view_override()):
        objs, problems, _ = import_ui.import_takes(bpy.context, g["files"])
        assert not problems, problems
        opts = AverageOptions()
        arms, inputs = run.read(bpy.context, objs)
        computed = average_recordings(inputs.takes, opts)
        every = run.finish(bpy.context, arms, inputs, computed, options=opts).object
        reduced = run.finish(bpy.context, arms, inputs, computed, options=opts.replace(keys="reduced")).object
    frames = frames_of(every)
    row = {"group": g["name"], "frames": len(frames), "every": action_compat.keyframe_count(every),
           "reduced": action_compat.keyframe_count(reduced),
           "unit_per_cm": keys.units_per_cm(inputs.takes[0])}
    row["deg"], row["dist"] = errors(every, reduced, frames)
    if cfg["decimate"]:
        ov = graph_area()
        ours = row["deg"]
        lo, hi, best = -7.0, 0.0, None
        for _ in range(cfg["steps"]):
            mid = 0.5 * (lo + hi)
            d = decimated(every, 10.0 ** mid, ov)
            n = action_compat.keyframe_count(d)
            deg, dist = errors(every, d, frames)
            remove(d)
            if deg <= ours:
                lo = mid
                if best is None or n < best[0]:
                    best = (n, deg, dist, 10.0 ** mid)
            else:
                hi = mid
        if best is not None:
            row["decimate"], row["dec_deg"], row["dec_dist"], row["margin"] = best
    return row

def work():
    for g in cfg["groups"]:
        try:
            bpy.ops.wm.read_homefile()
            rows.append(group(g))
            print("BENCH", json.dumps(rows[-1]), flush=True)
        except Exception:
            rows.append({"group": g["name"], "error": traceback.format_exc()[-800:]})
            print("BENCH-ERROR", g["name"], traceback.format_exc(), flush=True)
    json.dump(rows, open(os.path.join(WORK, "rows.json"), "w"))
    bpy.ops.wm.quit_blender()

bpy.app.timers.register(work, first_interval=1.0)
'''


def groups(host, inside, limit, only=()):
    """``[{name, files}]`` with the files copied into the chroot (paths as seen inside)."""
    out = []
    walks = host / "walks"
    for name, make in (("walk 30 fps", realdata.walker_30fps), ("walk 100 joints 60 fps",
                                                                realdata.skeleton_100_joints_60fps)):
        d = walks / make.__name__
        paths = make(d)
        out.append({"name": name, "files": [f"{inside}/{p.relative_to(host)}" for p in paths]})
    if DATA.is_dir():
        for folder in sorted(p for p in DATA.glob("*/*") if p.is_dir()):
            dst = host / "karate" / folder.parent.name / folder.name
            dst.mkdir(parents=True)
            files = sorted(folder.glob("*.bvh"))
            for f in files:
                shutil.copy2(f, dst / f.name)
            out.append({"name": f"{folder.parent.name}/{folder.name}",
                        "files": [f"{inside}/{(dst / f.name).relative_to(host)}" for f in files]})
    else:
        print(f"no karate data at {DATA}: walk fixtures only")
    out = [g for g in out if not only or any(w in g["name"] for w in only)]
    return out[:limit] if limit else out


def table(rows):
    ok = [r for r in rows if "error" not in r]
    dec = all("decimate" in r for r in ok)
    head = "| group | frames | every frame | reduced | x fewer | largest error deg | largest cm |"
    head += " Decimate keys | its error deg | margin |" if dec else ""
    lines = [head, "|" + " --- |" * (head.count("|") - 1)]
    for r in ok:
        cm = r["dist"] / r["unit_per_cm"]
        line = (f"| {r['group']} | {r['frames']} | {r['every']:,} | {r['reduced']:,} | "
                f"{r['every'] / r['reduced']:.1f} | {r['deg']:.3f} | {cm:.3f} |")
        if dec:
            line += f" {r['decimate']:,} | {r['dec_deg']:.3f} | {r['margin']:.2g} |"
        lines.append(line)
    fails = [f"\n{r['group']}: failed: {r['error'].strip().splitlines()[-1]}" for r in rows if "error" in r]
    if not ok:
        return "\n".join(lines + fails)
    tot = {k: sum(r[k] for r in ok) for k in ("every", "reduced")}
    total = (f"| **total** ({len(ok)} groups) | | {tot['every']:,} | {tot['reduced']:,} | "
             f"{tot['every'] / max(tot['reduced'], 1):.1f} | {max(r['deg'] for r in ok):.3f} | "
             f"{max(r['dist'] / r['unit_per_cm'] for r in ok):.3f} |")
    if dec:
        total += f" {sum(r['decimate'] for r in ok):,} | {max(r['dec_deg'] for r in ok):.3f} | |"
    return "\n".join(lines + [total] + fails)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--groups", type=int, default=0, help="only the first N groups (0: all)")
    ap.add_argument("--only", nargs="*", default=(), help="only groups whose name has one of these")
    ap.add_argument("--no-decimate", action="store_true", help="without Blender's Decimate")
    ap.add_argument("--steps", type=int, default=9, help="bisection steps of Decimate's margin")
    args = ap.parse_args(argv)
    if not (CHROOT / "usr" / "bin" / "blender").exists():
        print(f"no Blender chroot at {CHROOT} (tools/setup_env.sh chroot)")
        return 2
    inside = f"/tmp/aa-keys-{uuid.uuid4().hex[:10]}"
    host = CHROOT / inside.lstrip("/")
    ext = host / "ext"
    ext.mkdir(parents=True)
    try:
        ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
        for name in ("__init__.py", "blender_manifest.toml", "addon"):
            p = REPO / name
            (shutil.copytree(p, ext / name, ignore=ignore) if p.is_dir() else shutil.copy2(p, ext / name))
        cfg = {"groups": groups(host, inside, args.groups, args.only), "decimate": not args.no_decimate,
               "steps": args.steps}
        (host / "groups.json").write_text(json.dumps(cfg))
        (host / "bench.py").write_text(INNER)
        (host / "user").mkdir()
        subprocess.run(["bash", str(REPO / "tools" / "chroot_blender.sh"), "-b", "--factory-startup",
                        "--version"], capture_output=True, timeout=120, check=True)  # mounts
        env = dict(os.environ, AA_WORK=inside, BLENDER_USER_RESOURCES=f"{inside}/user")
        cmd = ["chroot", str(CHROOT), "/usr/bin/xvfb-run", "-a", "-s", "-screen 0 1280x800x24",
               "/usr/bin/blender", "--factory-startup", "--python-exit-code", "1",
               "--python", f"{inside}/bench.py"]
        proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
        rows_file = host / "rows.json"
        if not rows_file.exists():
            print((proc.stdout + proc.stderr)[-4000:])
            return 1
        rows = json.loads(rows_file.read_text())
    finally:
        shutil.rmtree(host, ignore_errors=True)
    print("Blender 4.3.2 (chroot, Xvfb); keys = keyframe points over the action's F-curves; "
          "errors over every frame and bone by fcurve.evaluate")
    print(table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
