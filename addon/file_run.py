"""Averaging BVH files with the core, the same way on every path (no ``bpy``).

The numpy command line and the Blender batch both call :func:`read_checked` then
:func:`average_read`: the files read by the core reader, the rules across them, the takes
prepared (pose frames, one frame rate, headings) and averaged with every joint's translation.
What they write and build from the result is theirs.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

from .core.bvh import read_bvh
from .core.prepare import Prepared, average_recordings
from .core.takes import take_from_bvh
from .inputs import InputFilesError, skeleton_difference, take_labels


@dataclass
class FileRun:
    """``datas``: every file's parse; ``prep``: the prepared takes; ``result``: the average,
    whose ``warnings`` start with the preparation's; ``warnings``: every note of the run, in
    the order they were logged."""

    datas: list
    prep: Prepared
    result: object
    warnings: list = field(default_factory=list)


def read_checked(inputs, fps=None):
    """Every file read with the core reader: ``(datas, warnings)``. Raises ``BvhError`` naming
    the file, or :class:`InputFilesError` for a take whose skeleton differs from the first's."""
    datas, caught = [], []
    for path in inputs:
        with warnings.catch_warnings(record=True) as w:
            warnings.simplefilter("always")
            datas.append(read_bvh(path, fps=fps))
        caught.extend(str(x.message) for x in w)
    names = datas[0].joint_names
    for path, d in zip(inputs[1:], datas[1:]):
        differs = skeleton_difference(names, d.joint_names)
        if differs:
            raise InputFilesError(f"{path}: skeleton differs from {inputs[0]}: {differs}")
    return datas, caught


def average_read(inputs, datas, caught, options, *, progress=None, log=None) -> FileRun:
    """The takes of ``datas`` prepared and averaged (:func:`core.prepare.average_recordings`);
    ``log(message)`` gets every warning."""
    takes = [take_from_bvh(d, name=label) for d, label in zip(datas, take_labels(inputs))]
    prep, result = average_recordings(takes, options, progress=progress)
    notes = list(dict.fromkeys(list(caught) + list(result.warnings)))
    for msg in notes:
        if log is not None:
            log(f"warning: {msg}")
    return FileRun(datas, prep, result, notes)
