"""The sample takes know their truth: the average must be closer to the template than the takes.

``sample_bvh/`` holds ten takes made from ``template.bvh`` by smooth time warps, about 1 degree
of smooth noise, a heading within +-6 degrees and a 21-29 cm forward slide. A good average
recovers the template: its normalized DTW distance to the template must be below that of the
typical take (the takes' median), for the body as a whole and for most bones, because the
independent per-take noise and heading offsets partly cancel in the average.
"""

import json
import warnings
from pathlib import Path

import numpy as np
import pytest

from addon.core import average_takes
from addon.core.bvh import read_bvh
from addon.core.dba import align
from addon.core.dtw import normalized_distance
from addon.core.pipeline import agree_signs
from addon.core.resample import resample_nearest
from addon.core.takes import take_from_bvh

SAMPLE = Path(__file__).resolve().parents[2] / "sample_bvh"


@pytest.fixture(scope="module")
def sample():
    truth = json.loads((SAMPLE / "truth.json").read_text())
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the samples are well-formed: no warning expected
        takes = [take_from_bvh(read_bvh(SAMPLE / t["file"])) for t in truth["takes"]]
        template = take_from_bvh(read_bvh(SAMPLE / truth["template"]["file"]))
    return truth, takes, template


def _distances(reference, seqs):
    """Per-bone and whole-body normalized distances of every sequence to ``reference``."""
    ref = reference
    n_b = ref.shape[1]
    per_bone = align(ref, seqs, mode="per-bone")
    whole = align(ref, seqs, mode="whole-body")
    n = seqs.shape[1]
    return normalized_distance(per_bone.cost, len(ref), n), normalized_distance(whole.cost, len(ref), n) / n_b


@pytest.mark.parametrize("mode", ["per-bone", "whole-body"])
def test_average_is_closer_to_the_template_than_the_takes(sample, mode):
    truth, takes, template = sample
    result = average_takes([t.quats for t in takes], root_positions=[t.root_positions for t in takes],
                           mode=mode, bone_names=takes[0].bones)
    n_l = result.frames
    prepared = agree_signs([template.quats] + [t.quats for t in takes])
    tmpl = prepared[0]
    takes_res = result.resampled
    avg = result.smoothed[None]
    bone_avg, body_avg = _distances(tmpl, avg)
    bone_takes, body_takes = _distances(tmpl, takes_res)
    # whole body: the average beats the median take by a clear margin
    assert body_avg[0] < 0.8 * np.median(body_takes), (body_avg, body_takes)
    # per bone: the average beats the median take on at least 80 % of the bones
    better = bone_avg[0] <= np.median(bone_takes, axis=0)
    assert better.mean() >= 0.8, [b for b, ok in zip(result.bone_names, better) if not ok]
    # the average has the length of the longest take (paper 2.4)
    assert n_l == max(t.n_frames for t in takes)


def test_average_root_travels_like_the_takes(sample):
    truth, takes, template = sample
    result = average_takes([t.quats for t in takes], root_positions=[t.root_positions for t in takes],
                           bone_names=takes[0].bones, iterations=30)
    root = result.root_smoothed
    steps = [np.linalg.norm(t.root_positions[-1] - t.root_positions[0]) for t in takes]
    travelled = np.linalg.norm(root[-1] - root[0])
    # the averaged root travels the takes' typical distance (21-29 cm slides, mean ~25 cm)
    assert min(steps) <= travelled <= max(steps), (travelled, steps)
    # and moves smoothly: no frame-to-frame jump larger than the takes' largest
    max_take_jump = max(np.abs(np.diff(t.root_positions, axis=0)).max() for t in takes)
    assert np.abs(np.diff(root, axis=0)).max() <= max_take_jump + 1e-9
