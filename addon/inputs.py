"""The input files of a run and the rules every front end applies across them (no ``bpy``;
the rules: docs/BAD_INPUT.md)."""

from __future__ import annotations

import os
from collections import Counter
from pathlib import Path


class InputFilesError(ValueError):
    """Bad input files: one line naming the file (its path as given)."""


def collect_files(items) -> list:
    """BVH paths from files and folders, in the given order (folders sorted by name).
    Raises :class:`InputFilesError` for an empty, missing or odd path or an empty folder."""
    paths = []
    for item in items:
        path = Path(item)
        if str(item) == "":
            raise InputFilesError("an input path is empty")
        if path.is_dir():
            found = sorted(q for q in path.iterdir() if q.suffix.lower() == ".bvh" and q.is_file())
            if not found:
                raise InputFilesError(f"{path}: folder holds no .bvh files")
            paths.extend(found)
        elif path.is_file():
            paths.append(path)
        elif path.exists():
            raise InputFilesError(f"{path}: is not a file or folder")
        else:
            raise InputFilesError(f"{path}: no such file or folder")
    return paths


def collect_inputs(items) -> list:
    """The takes of an average: :func:`collect_files`, then the rules across them (a file
    given twice, fewer than two takes), each an :class:`InputFilesError`."""
    paths = collect_files(items)
    seen = {}
    for p in paths:
        st = os.stat(p)
        key = (st.st_dev, st.st_ino)
        if key in seen:
            raise InputFilesError(f"{p}: is the same file as {seen[key]}; give every take once")
        seen[key] = p
    if len(paths) < 2:
        raise InputFilesError(f"{paths[0] if paths else 'inputs'}: averaging needs at least two takes, "
                              f"got {len(paths)}")
    return paths


def take_labels(paths) -> list:
    """A unique name per path: the file name, with as many parent folders as it takes to be
    unique (paths that cannot be told apart, from different roots, get a number)."""
    parts = [Path(p).parts for p in paths]
    depth = [1] * len(parts)
    while True:
        labels = ["/".join(pp[-d:]) for pp, d in zip(parts, depth)]
        counts = Counter(labels)
        clashes = [k for k, lab in enumerate(labels) if counts[lab] > 1 and depth[k] < len(parts[k])]
        if not clashes:
            break
        for k in clashes:
            depth[k] += 1
    seen = Counter()
    out = []
    for lab in labels:
        seen[lab] += 1
        out.append(lab if seen[lab] == 1 else f"{lab} ({seen[lab]})")
    return out


def skeleton_difference(first_names, names) -> str | None:
    """``None`` when the joint names are the same, else what differs, e.g.
    ``"lacks LeftHand; has extra joints Tail"``."""
    if list(names) == list(first_names):
        return None
    missing = [n for n in first_names if n not in names]
    extra = [n for n in names if n not in first_names]
    detail = [f"lacks {_few(missing)}"] if missing else []
    detail += [f"has extra joints {_few(extra)}"] if extra else []
    return "; ".join(detail) or "has the same joints in another order"


def _few(names, most: int = 8) -> str:
    return ", ".join(names[:most]) + (" ..." if len(names) > most else "")


def label_stem(label: str) -> str:
    """A take's label without ``.bvh``."""
    return label[:-4] if label.lower().endswith(".bvh") else label


def exclude(paths, names) -> list:
    """``paths`` without the takes named in ``names`` (a take's label, file name, stem or path
    as given). A name that matches no take is refused (a typo would silently keep the take)."""
    names = [str(n) for n in names or ()]
    if not names:
        return list(paths)
    labels = take_labels(paths)
    keep, used = [], set()
    for p, label in zip(paths, labels):
        keys = {label, Path(p).name, Path(p).stem, str(p), label_stem(label)}
        hit = [n for n in names if n in keys]
        used.update(hit)
        if not hit:
            keep.append(p)
    unknown = [n for n in names if n not in used]
    if unknown:
        raise InputFilesError(f"--exclude {unknown[0]}: no such take among the inputs "
                              f"({_few(labels, 6)})")
    if len(keep) < 2:
        raise InputFilesError(f"--exclude leaves {len(keep)} take{'s' if len(keep) != 1 else ''}; "
                              f"averaging needs at least two")
    return keep
