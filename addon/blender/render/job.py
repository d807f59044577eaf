"""Entry of the render child (``blender -b FILE --python job.py -- JOB.json``, or ``python
job.py --blend FILE -- JOB.json``): loads the addon by file location, runs each kind on a fresh
load, prints ``AA-PROGRESS kind done total label`` lines and writes the manifest."""
import importlib
import importlib.util
import json
import sys
import time
import traceback
from pathlib import Path

ROOT = "_average_actions"
PACKAGE = ROOT + ".blender.render"


def _package():
    root = Path(__file__).resolve().parent.parent.parent  # the addon folder
    if ROOT not in sys.modules:
        spec = importlib.util.spec_from_file_location(
            ROOT, root / "__init__.py", submodule_search_locations=[str(root)])
        mod = importlib.util.module_from_spec(spec)
        sys.modules[ROOT] = mod
        spec.loader.exec_module(mod)
    return importlib.import_module(PACKAGE)


def main(argv):
    args = argv[argv.index("--") + 1:] if "--" in argv else argv[1:]
    job = json.loads(Path(args[0]).read_text())
    import bpy

    blend = job["blend"]
    pre = argv[:argv.index("--")] if "--" in argv else argv
    if "--blend" in pre or Path(bpy.data.filepath or "/nonexistent").resolve() != Path(blend).resolve():
        bpy.ops.wm.open_mainfile(filepath=blend)
    _package()
    manifest = {"blender": bpy.app.version_string, "kinds": {}}
    for n, kind in enumerate(job["kinds"]):
        if n:
            bpy.ops.wm.open_mainfile(filepath=blend)
        mod = importlib.import_module(f"{PACKAGE}.{kind.replace('-', '_')}")

        def progress(done, total, label, _kind=kind):
            print(f"AA-PROGRESS {_kind} {done} {total} {label}", flush=True)

        t = time.perf_counter()
        result = mod.run(job, progress)
        result["seconds"] = round(time.perf_counter() - t, 3)
        manifest["kinds"][kind] = result
    Path(job["manifest"]).write_text(json.dumps(manifest, indent=1))
    print("AA-DONE", flush=True)


if __name__ == "__main__":
    try:
        main(sys.argv)
    except BaseException:
        traceback.print_exc()
        sys.stderr.flush()
        raise
