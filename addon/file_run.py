"""Averaging BVH files with the core, the same way on every path (no ``bpy``): the numpy command
line and the Blender batch both call :func:`read_checked` then :func:`average_read`."""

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


def read_noting(path, fps=None):
    """``(read_bvh(path, fps=fps), [the messages of its warnings])``, the warnings not shown."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        data = read_bvh(path, fps=fps)
    return data, [str(w.message) for w in caught]


def read_checked(inputs, fps=None):
    """Every file read with the core reader: ``(datas, warnings)``. Raises ``BvhError`` naming
    the file, or :class:`InputFilesError` for a take whose skeleton differs from the first's."""
    datas, notes = zip(*(read_noting(path, fps) for path in inputs))
    datas, caught = list(datas), [n for file_notes in notes for n in file_notes]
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
    for msg in notes if log is not None else ():
        log(f"warning: {msg}")
    return FileRun(datas, prep, result, notes)
