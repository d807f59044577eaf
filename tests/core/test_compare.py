"""Comparing a take against a reference finds what is wrong with it, and only that.

Nine of the sample takes make the reference; the tenth is compared unmodified (nothing may be
flagged) and with a known error: one bone turned by 20 to 25 degrees over 40-60 % of the take.
That bone must be flagged first, its flagged interval must cover at least 80 % of the injected
one, and no other bone may be flagged. Timing is checked with takes slowed down in a known
stretch; the kick phases against the template's known frames. On the real karate takes, a
held-out take of the same technique is compared with a take of another technique.
"""

import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from addon.core import average_takes
from addon.core.bvh import read_bvh
from addon.core.compare import compare_take, resample_rate
from addon.core.kick import PHASES, kick_phases, vertical
from addon.core.options import CompareOptions, OptionError
from addon.core.kinematics import world_positions
from addon.core.reference import build_reference
from addon.core.rotations import axis_angle_to_quat, quat_angle, quat_multiply
from addon.core.takes import take_from_bvh
from addon.core.timebase import slerp

from data_paths import karate_dir

SAMPLE = Path(__file__).resolve().parents[2] / "sample_bvh"
HELD = 9


@pytest.fixture(scope="module")
def sample():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        datas = [read_bvh(SAMPLE / f"take_{k:02d}.bvh") for k in range(10)]
    takes = [take_from_bvh(d, f"take_{k:02d}") for k, d in enumerate(datas)]
    refs = [t for k, t in enumerate(takes) if k != HELD]
    result = average_takes([t.quats for t in refs], root_positions=[t.root_positions for t in refs],
                           bone_names=takes[0].bones, take_names=[t.name for t in refs], iterations=30)
    offsets = np.stack([j.offset for j in datas[0].joints])
    ref = build_reference(result, offsets=offsets, parents=takes[0].parents, orders=takes[0].orders,
                          fps=takes[0].fps, per_bone=True)
    return takes, ref


def inject(quats, bone, angle_deg, axis, lo=0.4, hi=0.6):
    """``quats`` with ``bone`` turned by ``angle_deg`` about ``axis`` (in the bone's own space)
    on the frames from ``lo`` to ``hi`` of the take; returns (quats, first frame, last frame)."""
    q = np.array(quats, dtype=float)
    n = len(q)
    f0, f1 = int(round(lo * (n - 1))), int(round(hi * (n - 1)))
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    turn = axis_angle_to_quat(np.concatenate([[math.radians(angle_deg)], axis]))
    q[f0:f1 + 1, bone] = quat_multiply(q[f0:f1 + 1, bone], turn)
    return q, f0, f1


def overlap(intervals, s0, s1):
    """The share of ``[s0, s1]`` (seconds) covered by the flagged intervals."""
    cover = sum(max(0.0, min(iv["end_s"], s1) - max(iv["start_s"], s0)) for iv in intervals)
    return cover / (s1 - s0)


# --------------------------------------------------------------------------- finding errors


def test_the_unmodified_take_is_not_flagged(sample):
    takes, ref = sample
    t = takes[HELD]
    c = compare_take(ref, t.quats, take_name=t.name, fps=t.fps)
    assert c.flagged_bones == [] and c.intervals == {}
    assert not c.flagged.any()
    # it does come out of the band here and there, but never far enough for long enough
    assert c.share_beyond_spreads < 0.05
    assert np.nanmax(c.deviation_deg) < 10.0
    # and its bones are as far from the average as the reference takes' are (scores near 1)
    assert 0.5 < np.median(c.bone_score) < 2.0


# bone, angle (degrees), axis in the bone's own space: kicking and standing leg, arms, spine, head
CASES = [
    ("RightThigh", 22.0, (0.3, -0.2, 0.93)),
    ("LeftLeg", 24.0, (0.9, 0.4, 0.1)),
    ("LeftForearm", 20.0, (0.2, 0.9, -0.4)),
    ("RightHand", 25.0, (-0.5, 0.1, 0.86)),
    ("SpineMid", 21.0, (0.6, 0.0, 0.8)),
    ("Head", 23.0, (0.0, 1.0, 0.2)),
]


@pytest.mark.parametrize("bone,angle,axis", CASES, ids=[c[0] for c in CASES])
def test_an_injected_error_is_found_where_it_is(sample, bone, angle, axis):
    takes, ref = sample
    t = takes[HELD]
    b = t.bones.index(bone)
    q, f0, f1 = inject(t.quats, b, angle, axis)
    c = compare_take(ref, q, take_name=f"{t.name} ({bone} turned)", fps=t.fps)
    assert c.flagged_bones == [bone], c.flagged_bones
    s0, s1 = f0 / t.fps, f1 / t.fps
    assert overlap(c.intervals[bone], s0, s1) >= 0.8, (c.intervals[bone], s0, s1)
    # the flags stay on the injected stretch (a few frames of slack where the warp bends)
    for iv in c.intervals[bone]:
        assert s0 - 0.06 <= iv["start_s"] and iv["end_s"] <= s1 + 0.06, (iv, s0, s1)
    # and say by how much: the injected angle plus or minus the take's own noise
    worst = max(iv["max_deg"] for iv in c.intervals[bone])
    assert angle - 3 <= worst <= angle + 6, worst
    assert c.bone_percentile[b] == 100.0 and c.bone_score[b] > 2.0
    # the interval also reads in percent of the average motion: the average frames whose take
    # times are the interval's (this take runs ahead of the average here, so it is not 40-60 %)
    for iv in c.intervals[bone]:
        i0, i1 = iv["from_average_frame"], iv["to_average_frame"]
        assert iv["start_pct"] == pytest.approx(100 * i0 / (ref.frames - 1))
        assert iv["end_pct"] == pytest.approx(100 * i1 / (ref.frames - 1))
        assert c.take_time_s[i0] == pytest.approx(iv["start_s"], abs=0.03)
        assert c.take_time_s[i1] == pytest.approx(iv["end_s"], abs=0.03)


def test_a_knee_bent_further_during_the_snap_is_found_but_partly_taken_for_timing(sample):
    """A limitation of measuring after the whole-body warp, stated as a test: the kicking knee
    bent 22 degrees further (about its flexion axis X) during the fastest part of the kick
    looks, for part of that time, like a knee that is a few frames early or late, and the warp
    takes it so. The bone is still flagged first and alone, with the full angle."""
    takes, ref = sample
    t = takes[HELD]
    b = t.bones.index("RightLeg")
    q, f0, f1 = inject(t.quats, b, 22.0, (1.0, 0.0, 0.0))
    c = compare_take(ref, q, take_name=t.name, fps=t.fps)
    assert c.flagged_bones == ["RightLeg"]
    assert max(iv["max_deg"] for iv in c.intervals["RightLeg"]) > 19.0
    assert overlap(c.intervals["RightLeg"], f0 / t.fps, f1 / t.fps) > 0.2


def test_another_frame_rate_is_resampled_and_times_stay_in_seconds(sample):
    takes, ref = sample
    t = takes[HELD]
    b = t.bones.index("LeftForearm")
    q, f0, f1 = inject(t.quats, b, 22.0, (0.2, 0.9, -0.4))
    s0, s1 = f0 / t.fps, f1 / t.fps
    for fps in (50.0, 120.0):
        qq = resample_rate(q, t.fps, fps)
        c = compare_take(ref, qq, take_name="x", fps=fps)
        assert c.settings["resampled_from_fps"] == fps and c.fps == ref.fps and c.take_fps == fps
        assert c.flagged_bones == ["LeftForearm"], (fps, c.flagged_bones)
        assert overlap(c.intervals["LeftForearm"], s0, s1) >= 0.8
        assert c.duration_s == pytest.approx((len(q) - 1) / t.fps, abs=2 / fps)


def test_per_bone_mode(sample):
    takes, ref = sample
    t = takes[HELD]
    b = t.bones.index("RightThigh")
    q, f0, f1 = inject(t.quats, b, 22.0, (0.3, -0.2, 0.93))
    c = compare_take(ref, q, take_name="x", fps=t.fps, mode="per-bone")
    assert c.mode == "per-bone" and c.flagged_bones == ["RightThigh"]
    assert overlap(c.intervals["RightThigh"], f0 / t.fps, f1 / t.fps) >= 0.8
    clean = compare_take(ref, t.quats, take_name="x", fps=t.fps, mode="per-bone")
    assert clean.flagged_bones == []
    no_per_bone = build_reference_without_per_bone(ref)
    with pytest.raises(ValueError, match="holds no per-bone spreads"):
        compare_take(no_per_bone, q, take_name="x", fps=t.fps, mode="per-bone")


def build_reference_without_per_bone(ref):
    import dataclasses

    return dataclasses.replace(ref, spread_mean_bone_deg=None, spread_std_bone_deg=None)


def test_bones_are_picked_by_name(sample):
    takes, ref = sample
    t = takes[HELD]
    b = t.bones.index("Head")
    q, _, _ = inject(t.quats, b, 23.0, (0.0, 1.0, 0.2))
    order = np.random.default_rng(1).permutation(len(t.bones))
    extra = np.concatenate([q[:, order], q[:, :1]], axis=1)  # shuffled, plus one unknown bone
    names = [t.bones[i] for i in order] + ["Prop"]
    a = compare_take(ref, q, take_name="x", fps=t.fps)
    c = compare_take(ref, extra, take_name="x", fps=t.fps, bone_names=names)
    assert c.flagged_bones == a.flagged_bones == ["Head"]
    np.testing.assert_allclose(c.deviation_deg, a.deviation_deg, atol=1e-9)
    with pytest.raises(ValueError, match="x: bone Head of the reference is missing"):
        compare_take(ref, extra, take_name="x", fps=t.fps,
                     bone_names=[n.replace("Head", "Skull") for n in names])


def test_thresholds_change_what_is_flagged(sample):
    takes, ref = sample
    t = takes[HELD]
    b = t.bones.index("SpineMid")
    q, _, _ = inject(t.quats, b, 21.0, (0.6, 0.0, 0.8))
    assert compare_take(ref, q, take_name="x", fps=t.fps, threshold_deg=25.0).flagged_bones == []
    assert compare_take(ref, q, take_name="x", fps=t.fps, min_seconds=1.0).flagged_bones == []
    # with no degree threshold and one spread, the unmodified take's noise is flagged too
    loose = compare_take(ref, t.quats, take_name="x", fps=t.fps, threshold_deg=0.0, threshold_spreads=1.0,
                         spread_floor_deg=0.1)
    assert len(loose.flagged_bones) > 3


def test_deviation_is_the_angle_to_the_average_along_the_warp(sample):
    takes, ref = sample
    t = takes[HELD]
    c = compare_take(ref, t.quats, take_name="x", fps=t.fps)
    # the spread of the rule, as documented
    n_k = ref.n_takes
    f = math.sqrt((n_k + 1) / (n_k - 1))
    np.testing.assert_allclose(c.band_mean_deg, ref.spread_mean_deg * f)
    np.testing.assert_allclose(c.band_std_deg, np.maximum(ref.spread_std_deg * f, 2.0))
    np.testing.assert_allclose(c.spreads, (c.deviation_deg - c.band_mean_deg) / c.band_std_deg)
    # one frame by hand: average frame i against the take frames aligned to it
    i = ref.frames // 2
    times = c.take_time_bone_s[i]
    frame = int(round(times[0] * t.fps))
    ang = np.degrees(quat_angle(ref.average[i], t.quats[frame]))
    assert np.all(np.abs(ang - c.deviation_deg[i]) < 2.0)


# --------------------------------------------------------------------------- output


def test_json_document(sample):
    takes, ref = sample
    t = takes[HELD]
    b = t.bones.index("RightHand")
    q, _, _ = inject(t.quats, b, 25.0, (-0.5, 0.1, 0.86))
    c = compare_take(ref, q, take_name="take_09 turned", fps=t.fps)
    doc = json.loads(json.dumps(c.to_json()))
    for key in ("take", "bones", "bone_score", "bone_percentile", "flagged_bones", "intervals", "timing",
                "schema_version", "per_frame", "settings", "bone_distance"):
        assert key in doc, key
    assert doc["schema_version"] == 1 and doc["take"] == "take_09 turned" and doc["bones"] == t.bones
    assert doc["flagged_bones"] == ["RightHand"]
    (start, end, deg), = doc["intervals"]["RightHand"]
    iv = c.intervals["RightHand"][0]
    assert (start, end) == (round(iv["start_s"], 4), round(iv["end_s"], 4)) and deg == round(iv["max_deg"], 3)
    assert len(doc["bone_percentile"]) == len(t.bones)
    assert all(0 <= p <= 100 for p in doc["bone_percentile"])
    assert np.asarray(doc["per_frame"]["spreads"]).shape == (ref.frames, len(t.bones))
    assert "per_frame" not in c.to_json(per_frame=False)
    assert [r["from_pct"] for r in doc["timing"]["tenths"]] == list(range(0, 100, 10))


# --------------------------------------------------------------------------- timing


def _stretch(q, fps, lo, hi, factor):
    """``q`` with the stretch from ``lo`` to ``hi`` (fractions of the take) played ``factor``
    times slower: that stretch resampled at ``fps / factor``."""
    n = len(q)
    f0, f1 = int(round(lo * (n - 1))), int(round(hi * (n - 1)))
    mid = resample_rate(q[f0:f1 + 1], fps, fps * factor)
    return np.concatenate([q[:f0], mid, q[f1 + 1:]]), f0 / fps, f1 / fps


def test_a_slowed_stretch_shows_in_the_timing(sample):
    takes, ref = sample
    t = takes[HELD]
    clean = compare_take(ref, t.quats, take_name="x", fps=t.fps)
    q, s0, s1 = _stretch(t.quats, t.fps, 0.3, 0.7, 1.5)
    slow = compare_take(ref, q, take_name="x", fps=t.fps)
    added = 0.5 * (s1 - s0)
    assert slow.timing["total"]["take_s"] == pytest.approx(clean.timing["total"]["take_s"] + added, abs=0.03)
    assert slow.flagged_bones == []  # the same poses, only slower
    inside = outside = 0
    for a, b in zip(clean.timing["tenths"], slow.timing["tenths"]):
        t0, t1 = clean.take_time_s[a["from_frame"]], clean.take_time_s[a["to_frame"]]
        if s0 + 0.02 <= t0 and t1 <= s1 - 0.02:  # a tenth of the motion inside the slowed stretch
            assert b["take_s"] / a["take_s"] == pytest.approx(1.5, abs=0.2), (a, b)
            inside += 1
        elif t1 <= s0 - 0.02 or t0 >= s1 + 0.02:
            # unchanged up to the few frames by which a warp may slide where the body is still
            assert b["take_s"] == pytest.approx(a["take_s"], abs=0.05), (a, b)
            outside += 1
    assert inside >= 1 and outside >= 3
    # frame by frame: the slowed take's clock is the unmodified one's, stretched where it was
    tc = clean.take_time_s
    want = np.where(tc < s0, tc, np.where(tc <= s1, s0 + 1.5 * (tc - s0), tc + added))
    err = np.abs(slow.take_time_s - want)
    assert np.median(err) < 0.02 and np.percentile(err, 95) < 0.06, (np.median(err), np.percentile(err, 95))


def test_a_slower_take_is_called_slower_and_a_faster_one_faster(sample):
    takes, ref = sample
    t = takes[HELD]
    clean = compare_take(ref, t.quats, take_name="x", fps=t.fps)
    for factor, verdict in ((1.4, "slower"), (1 / 1.4, "faster")):
        c = compare_take(ref, resample_rate(t.quats, t.fps, t.fps * factor), take_name="x", fps=t.fps)
        assert c.timing["total"]["verdict"] == verdict
        total = clean.timing["total"]["take_s"]
        assert c.timing["total"]["take_s"] == pytest.approx(factor * total, abs=0.02)
        # every stretch takes the factor times as long as in the unmodified take (+- 2 frames)
        for key in ("tenths", "phases"):
            for a, b in zip(clean.timing[key], c.timing[key]):
                assert b["take_s"] == pytest.approx(factor * a["take_s"], abs=0.02), (key, a, b)
                assert b["ratio"] == pytest.approx(b["take_s"] / b["reference_mean_s"], abs=1e-3)
                assert b["verdict"] in ("as usual", verdict) or b["verdict"] == a["verdict"], (a, b)
                # the documented rule: beyond 2 standard deviations, 10 % and 2 frames
                tol = max(2 * b["reference_std_s"], 0.1 * b["reference_mean_s"], 0.02)
                rule = ("slower" if b["take_s"] > b["reference_mean_s"] + tol else
                        "faster" if b["take_s"] < b["reference_mean_s"] - tol else "as usual")
                assert b["verdict"] == rule, b
        called = sum(r["verdict"] == verdict for r in c.timing["tenths"] + c.timing["phases"])
        before = sum(r["verdict"] == verdict for r in clean.timing["tenths"] + clean.timing["phases"])
        assert called >= before + 2, (verdict, called, before)


def test_kick_phases_of_the_template():
    data = read_bvh(SAMPLE / "template.bvh")
    t = take_from_bvh(data)
    p = world_positions(t)
    truth = json.loads((SAMPLE / "truth.json").read_text())["template"]["phases"]
    ph = kick_phases(p, t.parents, t.bones)
    assert ph["effector"] == "RightFoot" and ph["up"] == "+Y"
    f = ph["frames"]
    assert list(f) == list(PHASES)
    assert f["highest point"] == truth["extension"]
    assert truth["knee_up"] <= f["rise"] <= truth["chamber"]
    assert truth["chamber"] <= f["top speed"] <= truth["rechamber"]
    assert truth["rechamber"] <= f["return"] <= truth["landing"]
    assert f["start"] == 0 and f["end"] == len(p) - 1


def test_the_reference_timing_has_the_kick_phases(sample):
    takes, ref = sample
    t = takes[HELD]
    c = compare_take(ref, t.quats, take_name="x", fps=t.fps)
    src = c.timing["phase_source"]
    assert src["effector"] == "RightFoot"
    rows = c.timing["phases"]
    assert rows[0]["from"] == "start" and rows[-1]["to"] == "end"
    assert all(r["to_frame"] > r["from_frame"] for r in rows)
    assert sum(r["take_s"] for r in rows) == pytest.approx(c.timing["total"]["take_s"], abs=1e-3)
    # the unmodified take keeps the usual pace over the whole motion
    assert c.timing["total"]["verdict"] == "as usual"


def test_the_vertical_follows_the_body():
    data = read_bvh(SAMPLE / "template.bvh")
    t = take_from_bvh(data)
    p = world_positions(t)
    assert vertical(p) == (1, 1.0)
    # the same body with Z up (Y -> Z) and upside down (Y -> -Y)
    assert vertical(p[..., [0, 2, 1]]) == (2, 1.0)
    assert vertical(p * [1, -1, 1]) == (1, -1.0)


# --------------------------------------------------------------------------- rate and input


def test_slerp_and_rate_resampling_follow_a_constant_turn():
    omega = 2.0  # radians per second about a fixed axis
    axis = np.array([0.0, 0.6, 0.8])

    def turn(t):
        t = np.asarray(t, dtype=float)
        aa = np.concatenate([omega * t[:, None], np.broadcast_to(axis, (len(t), 3))], -1)
        return axis_angle_to_quat(aa)

    q = turn(np.arange(101) / 100.0)[:, None]  # (101, 1, 4): one second at 100 fps
    for fps in (30.0, 60.0, 240.0):
        out = resample_rate(q, 100.0, fps)
        n = int(math.floor(100 * fps / 100.0 + 1e-9)) + 1
        assert out.shape == (n, 1, 4)
        want = turn(np.arange(n) / fps)[:, None]
        assert np.degrees(quat_angle(out, want)).max() < 1e-5
    # half way between a quaternion and the negated other one is still the middle rotation
    a, b = turn(np.array([0.0]))[0], -turn(np.array([0.5]))[0]
    mid = slerp(a, b, 0.5)
    assert np.degrees(quat_angle(mid, turn(np.array([0.25]))[0])) < 1e-9


def test_bad_input_names_the_take(sample):
    takes, ref = sample
    t = takes[HELD]
    q = t.quats
    with pytest.raises(ValueError, match="kick.bvh: has 19 bones, the reference has 20"):
        compare_take(ref, q[:, :19], take_name="kick.bvh", fps=100)
    bad = q.copy()
    bad[3, 2] = np.nan
    with pytest.raises(ValueError, match="kick.bvh: contains NaN"):
        compare_take(ref, bad, take_name="kick.bvh", fps=100)
    bad[3, 2] = 0
    with pytest.raises(ValueError, match="kick.bvh: zero quaternion at frame 3, LeftLeg"):
        compare_take(ref, bad, take_name="kick.bvh", fps=100)
    with pytest.raises(ValueError, match="kick.bvh: frame rate must be a positive"):
        compare_take(ref, q, take_name="kick.bvh", fps=0)
    # the settings are checked by CompareOptions (the public boundary), not again by compare_take
    with pytest.raises(OptionError, match="^compare-mode: .per-joint. is not one of"):
        CompareOptions(compare_mode="per-joint").validated()
    with pytest.raises(OptionError, match=r"^spread-floor-deg: 0 is out of range \(expected > 0"):
        CompareOptions(spread_floor_deg=0).validated()
    with pytest.raises(ValueError, match="kick.bvh: needs at least 2 frames"):
        compare_take(ref, q[:1], take_name="kick.bvh", fps=100)


# --------------------------------------------------------------------------- real takes


def _karate(group):
    folder = karate_dir() / group
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # every karate file says "Frame Time: 0.0"
        datas = [read_bvh(folder / f"sample{k}.bvh", fps=100.0) for k in range(10)]
    return datas, [take_from_bvh(d, f"{group}/sample{k}") for k, d in enumerate(datas)]


def _karate_reference(datas, takes, iterations=10):
    result = average_takes([t.quats for t in takes], bone_names=takes[0].bones,
                           take_names=[t.name for t in takes], iterations=iterations)
    return build_reference(result, offsets=np.stack([j.offset for j in datas[0].joints]),
                           parents=takes[0].parents, orders=takes[0].orders, fps=100.0)


@pytest.fixture(scope="module")
def yoko_geri_right():
    datas, takes = _karate("ShoriunRiu_1/yoko_geri_right")
    return takes, _karate_reference(datas, takes[:9])


def test_leave_one_out_on_real_takes(yoko_geri_right):
    """The tenth take of a group against the average of the other nine: it leaves the band on
    some bone-frames (real takes vary more than noise) but far less than another technique."""
    takes, ref = yoko_geri_right
    c = compare_take(ref, takes[9].quats, take_name=takes[9].name, fps=100.0)
    assert c.share_beyond_spreads < 0.2
    assert c.timing["phase_source"]["effector"] == "RightFoot"
    datas, mae = _karate("ShoriunRiu_1/mae_geri_right")
    other = compare_take(ref, mae[0].quats, take_name=mae[0].name, fps=100.0)
    assert other.share_beyond_spreads > 2 * c.share_beyond_spreads
    assert len(other.flagged_bones) > len(c.flagged_bones)


@pytest.mark.parametrize("performer,side", [("ShoriunRiu_1", "right"), ("ShoriunRiu_2", "left")])
def test_another_technique_is_flagged_on_the_kicking_leg(performer, side, yoko_geri_right):
    """A front kick (mae geri) against the side kick (yoko geri) of the same performer and leg:
    the kicking leg's thigh is flagged, with tens of degrees."""
    if performer == "ShoriunRiu_1" and side == "right":
        ref = yoko_geri_right[1]
    else:
        datas, takes = _karate(f"{performer}/yoko_geri_{side}")
        ref = _karate_reference(datas, takes[:9])
    _, mae = _karate(f"{performer}/mae_geri_{side}")
    thigh = f"{side.capitalize()}Thigh"
    for t in mae[:2]:
        c = compare_take(ref, t.quats, take_name=t.name, fps=100.0)
        assert thigh in c.flagged_bones, (t.name, c.flagged_bones)
        assert max(iv["max_deg"] for iv in c.intervals[thigh]) > 30.0
        # tens of degrees beyond the takes' spread on the kicking leg (its rank among the bones
        # is no measure: the standing leg and the arms differ too, and on ShoriunRiu_2's second
        # take ranks 3 to 6 lie within 1.5 degrees, their order changing with the rounds)
        kicking = [iv["max_excess_deg"] for b in c.flagged_bones if b.startswith(side.capitalize()) and
                   any(w in b for w in ("Thigh", "Leg", "Foot")) for iv in c.intervals[b]]
        assert max(kicking, default=0.0) > 25.0, c.flagged_bones
