"""Feet: contacts, the skating measure, two-bone IK and locking, on synthetic walks with known
contacts and on the walk fixtures."""

import json

import numpy as np
import pytest

from addon.core import feet as F
from addon.core import ik
from addon.core.dba import Alignment
from addon.core.kinematics import forward_kinematics
from addon.core.rotations import axis_angle_to_quat, quat_angle, quat_multiply, quat_to_matrix

# a Y-up leg in metres: Hips -> LeftUpLeg -> LeftLeg -> LeftFoot -> LeftToeBase
NAMES = ["Hips", "LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase"]
PARENTS = [-1, 0, 1, 2, 3]
OFFSETS = np.array([[0, 0.95, 0], [0.1, -0.05, 0], [0, -0.45, 0], [0, -0.45, 0], [0, -0.05, 0.12]])
LEG = 0.9  # thigh + shin
FPS = 60.0


def rot(axis, angle):
    angle = np.broadcast_to(np.asarray(angle, dtype=np.float64), np.shape(angle))
    aa = np.zeros(np.shape(angle) + (4,))
    aa[..., 0] = angle
    aa[..., 1:] = axis
    return axis_angle_to_quat(aa)


def walk(n=90, slide=0.6, bob=0.0, knee_deg=45.0):
    """The leg walking forward on the spot: hips travel +Z, the foot is down (on the floor, the
    knee bent forward) on frames 20..59 and slides ``slide`` m/s there; ``bob`` m of hip rise."""
    t = np.arange(n) / FPS
    q = np.zeros((n, 5, 4))
    q[..., 0] = 1.0
    knee = np.radians(knee_deg) + 0.1 * np.sin(2 * np.pi * t)
    q[:, 1] = rot([1, 0, 0], -knee / 2)  # the thigh forward
    q[:, 2] = rot([1, 0, 0], knee)  # the knee bends (shin back)
    q[:, 3] = rot([1, 0, 0], -knee / 2)  # the foot flat
    tr = np.repeat(OFFSETS[None], n, axis=0)
    down = (np.arange(n) >= 20) & (np.arange(n) < 60)
    height = np.where(down, 0.0, 0.15 * np.sin(np.pi * np.clip((np.arange(n) - 60) / 30.0, 0, 1)))
    w, _ = forward_kinematics(PARENTS, q, tr)
    tr[:, 0, 1] += (w[0, 3, 1] - w[:, 3, 1]) + height + bob * np.sin(np.pi * t)  # the ankle at `height`
    tr[:, 0, 2] += np.cumsum(np.where(down, slide, 1.2)) / FPS
    return q, tr, down


def world(q, tr):
    return forward_kinematics(PARENTS, q, tr)


def test_foot_joints_and_the_hips():
    names = ["Hips", "LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToe_End", "RightAnkle", "Spine"]
    assert F.foot_joints(names) == [3, 4, 5]
    assert F.foot_joints(names, "LeftFoot, RightAnkle") == [3, 5]
    with pytest.raises(ValueError, match="^foot-joints: no joint named 'Heel'"):
        F.foot_joints(names, "Heel")
    assert F.hips_joint(NAMES, PARENTS, [3, 4]) == 2  # one leg: the knee is their last common joint
    assert F.hips_joint(["Root", "Hips", "L", "LF", "R", "RF"], [-1, 0, 1, 2, 1, 4], [3, 5]) == 1
    assert F.legs(PARENTS, [3, 4]) == [(1, 2, 3, [3, 4])]


def test_skating_counts_sliding_frame_pairs_near_the_floor():
    n = 11
    w = np.zeros((n, 2, 3))
    w[:, 0, 1] = 0.95  # the hips
    w[:5, 1, 2] = np.arange(5) * 0.02  # 0.02 m per frame at 50 fps: 1 m/s, on the floor
    w[5:, 1, 2] = 0.08
    w[5:, 1, 1] = np.r_[0.0, 0.0, 0.2, 0.2, 0.2, 0.2]  # then still, then up
    g = F.Ground(w, [1], 0, "Y")
    assert g.scale == pytest.approx(1.0) and g.floor[0] == pytest.approx(0.0)
    m = F.skating(w, g, 50.0)
    assert m["contact_pairs"] == 6  # frames 0..6
    assert m["ratio"] == pytest.approx(4 / 10)  # the 4 sliding pairs of 10
    assert m["slide"] == pytest.approx(0.08 / 6)


def test_contacts_with_hysteresis_and_a_minimum_length():
    n = 40
    w = np.zeros((n, 2, 3))
    w[:, 0, 1] = 0.95
    h = np.full(n, 0.3)
    h[5:15] = 0.0
    h[15:18] = 0.06  # over the threshold, under 1.5 x: still in contact
    h[25:27] = 0.0  # too short at 60 fps (0.05 s = 3 frames)
    w[:, 1, 1] = h
    w[:, 1, 2] = np.where(np.arange(n) < 10, 0.0, (np.arange(n) - 10) * 0.001)  # slow
    g = F.Ground(w, [1], 0, "Y")
    g.floor[:], g.scale = 0.0, 1.0
    c = F.contacts(w, g, 60.0)[:, 0]
    assert np.flatnonzero(c).tolist() == list(range(5, 18))
    assert F.intervals(c, 60.0) == [[round(5 / 60, 6), round(17 / 60, 6)]]


def test_carried_contacts_hold_through_the_average_s_jitter_near_the_floor():
    q, tr, down = walk(slide=0.0)  # planted on frames 20..59
    w, _ = world(q, tr)
    w[40, 3:, 2] += 0.05  # one frame 5 cm off: 1.5 m/s either side at 60 fps
    g = F.Ground(w, [3, 4], 0, "Y")
    own = F.contacts(w, g, FPS)[:, 0]
    assert own[20:39].all() and not own[39:42].any() and own[42:60].all()  # split by the jitter
    held = F.contacts(w, g, FPS, carried=np.repeat(down[:, None], 2, axis=1))[:, 0]
    assert held[20:60].all()  # the takes' contact holds it together
    anywhere = F.contacts(w, g, FPS, carried=np.ones((len(w), 2), bool))[:, 0]
    low = g.heights(w)[:, 0] < F.HYSTERESIS * F.CONTACT_M
    assert not anywhere[~low].any()  # never where the foot is off the floor


def test_the_hips_carry_a_lone_planted_foot_frame_by_frame():
    q, tr, down = walk(slide=0.15)
    contact = down[:, None] & np.array([[True, False]])
    q2, tr2 = F.lock_feet(q, tr, PARENTS, contact, [3, 4], "Y", FPS, turn=False)
    np.testing.assert_array_equal(q2, q)  # no rotation changes
    w0, w2 = world(q, tr)[0], world(q2, tr2)[0]
    ground = w2[20:60, 3][:, [0, 2]]
    assert np.abs(ground - ground[0]).max() < 1e-12  # still on the ground through the interval
    np.testing.assert_allclose(w2[:, 3, 1], w0[:, 3, 1])  # heights unchanged
    shift = tr2[:, 0] - tr[:, 0]
    assert np.all(shift[:21] == 0.0)  # before the contact nothing moved
    np.testing.assert_allclose(shift[60:], np.repeat(shift[59:60], len(q) - 60, axis=0))  # no jump after


def test_carrying_the_feet_the_hips_step_at_most_the_limit():
    q, tr, down = walk(slide=1.2)  # the hips at 1.2 m/s throughout
    tr[:, 3, 2] -= 2.0 * np.clip(np.arange(len(q)) - 20, 0, 39) / FPS  # the foot pushed back 2 m/s in contact
    contact = down[:, None] & np.array([[True, False]])
    own = np.linalg.norm(np.diff(world(q, tr)[0][:, 0], axis=0), axis=-1).max()
    free = world(*F.lock_feet(q, tr, PARENTS, contact, [3, 4], "Y", FPS, turn=False))[0]
    assert np.linalg.norm(np.diff(free[:, 0], axis=0), axis=-1).max() > 1.3 * own  # the carry would outrun
    limit = 1.1 * own
    held = world(*F.lock_feet(q, tr, PARENTS, contact, [3, 4], "Y", FPS, turn=False, carry_limit=limit))[0]
    steps = np.linalg.norm(np.diff(held[:, 0], axis=0), axis=-1)
    assert steps.max() <= limit + 1e-12 and steps.max() > limit - 1e-9  # up to the limit, not beyond
    slide = np.linalg.norm(np.diff(held[20:60, 3][:, [0, 2]], axis=0), axis=-1)
    before = np.linalg.norm(np.diff(world(q, tr)[0][20:60, 3][:, [0, 2]], axis=0), axis=-1)
    assert slide.max() < 0.5 * before.max()  # the foot slides less than it did


def test_locking_plants_the_foot_s_rotation_and_fades_the_correction_out():
    q, tr, down = walk(slide=0.15)
    q[:, 3] = quat_multiply(q[:, 3], rot([1, 0, 0], 0.3 * np.sin(np.arange(len(q)) / 10.0)))  # the foot rocks
    w0, wq0 = world(q, tr)
    contact = down[:, None] & np.array([[True, False]])
    q2, tr2 = F.lock_feet(q, tr, PARENTS, contact, [3, 4], "Y", FPS, root_moves=False)
    w2, wq2 = world(q2, tr2)
    assert np.degrees(quat_angle(wq2[20:60, 3], wq2[20:21, 3])).max() < 1e-5  # one rotation
    toe = w2[20:60, 4]
    assert np.abs(toe - toe.mean(axis=0)).max() < 1e-6 * LEG  # the toes stand still too
    # after the interval the ankle is its own path moved by the end's correction, fading
    fade = F._targets(w0[:, 3], down, int(round(F.BLEND_S * FPS)))[0]  # the blend weight
    correction = w2[59, 3] - w0[59, 3]
    for t in range(60, 66):
        np.testing.assert_allclose(w2[t, 3] - w0[t, 3], fade[t] * correction, atol=1e-6 * LEG)


def test_contacts_of_the_average_follow_most_takes_along_the_path():
    n, k = 10, 3
    i = np.tile(np.arange(n), k)
    j = i.copy()
    take = np.repeat(np.arange(k), n)
    al = Alignment(np.zeros(k), 0.0, take, None, i, j)
    cs = [np.zeros((n, 1), bool) for _ in range(k)]
    cs[0][2:8] = cs[1][3:9] = cs[2][0:2] = True
    got = F.average_contacts(cs, al, [0], [n] * k, n, 60.0)[:, 0]
    assert np.flatnonzero(got).tolist() == list(range(3, 8))


@pytest.mark.parametrize("seed", range(5))
def test_two_bone_ik_reaches_the_target_with_the_knee_on_its_side(seed):
    rng = np.random.default_rng(seed)
    n = 200
    q = np.zeros((n, 5, 4))
    q[..., 0] = 1.0
    q[:, 0] = rot(rng.normal(size=(n, 3)) / np.sqrt(3), rng.uniform(-0.5, 0.5, n))
    q[:, 1] = rot([1, 0, 0], rng.uniform(-1.0, 0.2, n))
    q[:, 2] = rot([1, 0, 0], rng.uniform(0.2, 1.5, n))  # bent forward
    tr = np.repeat(OFFSETS[None], n, axis=0)
    w, wq = world(q, tr)
    hip, knee, ankle = w[:, 1], w[:, 2], w[:, 3]
    # targets anywhere within reach of the hip
    direction = rng.normal(size=(n, 3))
    direction /= np.linalg.norm(direction, axis=-1, keepdims=True)
    target = hip + direction * rng.uniform(0.1, LEG * (1 - ik.SOFT), n)[:, None]  # within the hard reach
    normal = ik.bend_normals(hip, knee, ankle, quat_to_matrix(wq[:, 1]))
    thigh, shin, reached = ik.two_bone_ik(hip, knee, ankle, target, normal)
    np.testing.assert_allclose(reached, target, atol=1e-12)
    # turn the joints as lock_feet does and run the kinematics again
    from addon.core.rotations import matrix_to_quat, quat_conjugate

    hip_w = quat_multiply(matrix_to_quat(thigh), wq[:, 1])
    knee_w = quat_multiply(matrix_to_quat(shin), wq[:, 2])
    q2 = q.copy()
    q2[:, 1] = quat_multiply(quat_conjugate(wq[:, 0]), hip_w)
    q2[:, 2] = quat_multiply(quat_conjugate(hip_w), knee_w)
    w2, _ = world(q2, tr)
    assert np.abs(w2[:, 3] - target).max() < 1e-6 * LEG
    np.testing.assert_allclose(np.linalg.norm(w2[:, 2] - w2[:, 1], axis=-1), 0.45, atol=1e-12)
    # the knee on its side: the plane through hip, knee and ankle turns the least, its normal
    # keeps its direction (the knee bends forward as it did)
    assert np.all(np.sum(np.cross(ankle - hip, knee - hip) * normal, axis=-1) > 0)
    new_n = np.cross(w2[:, 3] - w2[:, 1], w2[:, 2] - w2[:, 1])
    assert np.all(np.sum(new_n * normal, axis=-1) > 0)


def test_locking_plants_the_foot_keeps_its_rotation_and_blends_continuously():
    q, tr, down = walk(slide=0.15)
    w0, wq0 = world(q, tr)
    assert np.linalg.norm(np.diff(w0[20:60, 3], axis=0), axis=-1).min() > 0.002  # it slides
    contact = down[:, None] & np.array([[True, False]])
    q2, tr2 = F.lock_feet(q, tr, PARENTS, contact, [3, 4], "Y", FPS, root_moves=False)
    w2, wq2 = world(q2, tr2)
    spot = w2[20:60, 3]
    assert np.abs(spot - spot.mean(axis=0)).max() < 1e-6 * LEG  # one target through the interval
    np.testing.assert_allclose(spot.mean(axis=0), w0[20:60, 3].mean(axis=0), atol=1e-9)
    # the foot's world rotation kept, the toes riding along, nothing else changed
    assert np.degrees(quat_angle(wq2[:, 3], wq0[:, 3])).max() < 1e-5  # matrix_to_quat's precision
    np.testing.assert_allclose(w2[:, 4] - w2[:, 3], w0[:, 4] - w0[:, 3], atol=1e-9)
    np.testing.assert_allclose(q2[:, [0, 4]], q[:, [0, 4]], atol=1e-12)
    np.testing.assert_allclose(tr2, tr)  # the hips stay
    far = np.r_[0:20 - 7, 60 + 7:len(q)]  # beyond the 0.1 s blends nothing moves
    np.testing.assert_allclose(w2[far], w0[far], atol=1e-9)
    # the blends are continuous: the ankle steps at most the walk's step plus the smoothstep's
    # steepest share (1.5 / 6 frames) of its distance to the target; no knee flips
    step0 = np.linalg.norm(np.diff(w0[:, 3], axis=0), axis=-1).max()
    gap = np.linalg.norm(w0[:, 3] - spot.mean(axis=0), axis=-1)[[19, 60]].max() + 6 * step0
    assert np.linalg.norm(np.diff(w2[:, 3], axis=0), axis=-1).max() <= step0 + 1.5 / 6 * gap
    k2 = F.knee_angles(w2, F.legs(PARENTS, [3, 4]))
    assert np.degrees(np.abs(np.diff(k2, axis=0))).max() < 10.0 and np.all(k2 < np.pi)
    weights = F._targets(w0[:, 3], down, 6)[0]
    assert weights.max() == 1.0 and np.abs(np.diff(weights)).max() <= 1.5 / 6


def test_the_hips_carry_most_of_a_lone_planted_foots_slide():
    q, tr, down = walk(slide=0.15)
    contact = down[:, None] & np.array([[True, False]])
    q2, tr2 = F.lock_feet(q, tr, PARENTS, contact, [3, 4], "Y", FPS)
    w2, _ = world(q2, tr2)
    assert np.abs(w2[20:60, 3] - w2[20:60, 3].mean(axis=0)).max() < 1e-6 * LEG
    q3, _ = F.lock_feet(q, tr, PARENTS, contact, [3, 4], "Y", FPS, root_moves=False)
    turned, alone = quat_angle(q2[:, 2], q[:, 2]), quat_angle(q3[:, 2], q[:, 2])
    assert turned.mean() < 0.75 * alone.mean()  # the knee turns less than with the hips held
    np.testing.assert_allclose(tr2[:, 1:], tr[:, 1:])  # only the root moved
    step = np.linalg.norm(np.diff(tr2[:, 0], axis=0), axis=-1)
    assert step.max() < 1.5 * np.linalg.norm(np.diff(tr[:, 0], axis=0), axis=-1).max()  # no jumps


def test_knee_steps_over_the_limit_are_spread_turning_only_the_knees():
    q, tr, _down = walk(slide=0.0)
    q[40, 2] = quat_multiply(q[40, 2], rot([1, 0, 0], 0.5))  # a one-frame spike: the knee bends 29 deg more
    q[70:, 2] = rot([1, 0, 0], np.zeros(len(q) - 70))  # then snaps straight
    w0, _ = world(q, tr)
    legs = F.legs(PARENTS, [3, 4])
    before = F.knee_angles(w0, legs)[:, 0]
    limit = 0.1
    assert np.abs(np.diff(before)).max() > 5 * limit
    q2 = F.limit_knees(q, tr, PARENTS, legs, limit)
    w2, _ = world(q2, tr)
    after = F.knee_angles(w2, legs)[:, 0]
    assert np.abs(np.diff(after)).max() <= limit + 1e-7  # arccos near a straight knee: 1e-8
    np.testing.assert_allclose(q2[:, [0, 1, 3, 4]], q[:, [0, 1, 3, 4]], atol=1e-12)  # only the knee turned
    np.testing.assert_allclose(w2[:, :3], w0[:, :3], atol=1e-12)  # the thigh stays
    changed = np.flatnonzero(np.abs(after - before) > 1e-9)
    assert set(changed) <= set(range(37, 44)) | set(range(60, 81))  # only around the spike and the snap
    # the knee bends forward as it did, also where it was straight
    side = np.cross(w0[:, 3] - w0[:, 1], w0[:, 2] - w0[:, 1])[:60].mean(axis=0)
    assert np.all(np.cross(w2[:, 3] - w2[:, 1], w2[:, 2] - w2[:, 1])[changed] @ side > 0)
    # with a distance, the clipping that stays closest: here any change from frame 70 on costs
    late = F.limit_knees(q, tr, PARENTS, legs, limit, lambda o, b: np.abs(o[70:, 0] - q[70:, 2]).sum(keepdims=True)[None])
    snap = F.knee_angles(world(late, tr)[0], legs)[:, 0]
    assert np.abs(np.diff(snap)).max() <= limit + 1e-7 and np.abs(snap - before)[70:].max() < 1e-7
    assert np.abs(snap - before)[63:70].min() > 0.1  # straightening before the snap instead


def test_out_of_reach_the_hips_come_down_smoothly():
    q, tr, down = walk(slide=0.15, bob=0.06, knee_deg=8.0)  # nearly straight; the hips rise 6 cm
    contact = down[:, None] & np.array([[True, False]])
    q2, tr2 = F.lock_feet(q, tr, PARENTS, contact, [3, 4], "Y", FPS)
    w2, _ = world(q2, tr2)
    drop = tr[:, 0, 1] - tr2[:, 0, 1]
    assert drop.max() > 0.01 and drop.min() >= 0
    assert np.abs(np.diff(drop, 2)).max() < 0.1 * drop.max()  # smooth
    spot = w2[20:60, 3]
    assert np.abs(spot - spot.mean(axis=0))[:, [0, 2]].max() < 1e-6 * LEG  # on one spot
    # its height: planted inside the interval, its own at the ends (it rises with the hips here)
    blend = int(round(F.BLEND_S * FPS))
    w0 = world(q, tr)[0]
    inner = spot[blend:-blend, 1]
    assert np.abs(inner - inner.mean()).max() < 1e-6 * LEG
    np.testing.assert_allclose(w2[[20, 59], 3, 1], w0[[20, 59], 3, 1], atol=1e-6 * LEG)
    assert np.abs(np.diff(spot[:, 1])).max() < 2.0 / blend * np.abs(w0[20:60, 3, 1] - inner.mean()).max()


def test_the_distance_budget_goes_to_the_intervals_that_slide_most_for_their_cost():
    # four contact intervals on two feet; locking one alone adds `cost` times its share squared
    # to the distance (as turning a leg does), and it slides `slide` per frame
    n = 40
    locked = np.zeros((n, 2), dtype=bool)
    spans = {(0, 2, 9): (1.0, 0.01), (0, 20, 29): (4.0, 0.01), (1, 5, 14): (1.0, 0.0), (1, 25, 34): (0.5, 0.02)}
    cost_of, slide = np.zeros((n, 2)), np.zeros((n, 2))
    for (c, a, b), (cost, per_frame) in spans.items():
        locked[a:b + 1, c] = True
        cost_of[a:b + 1, c] = cost / (b - a + 1)
        slide[a:b + 1, c] = per_frame
    average = np.zeros((n, 2, 4))
    average[..., 0] = 1.0
    base = 10.0

    def locked_with(share):
        out = average.copy()
        out[:, 0, 1] = np.sum(cost_of * share ** 2, axis=1)  # carries the added distance per frame
        return out, None

    def distance(avg, bones, each=base / 2):  # (K = 1, b): bone 0 grows
        return np.array([[each + (avg[:, n, 1].sum() if b == 0 else 0.0) for n, b in enumerate(bones)]])

    share = F._shares(locked_with, average, distance, locked, slide)
    grown = float(np.sum(cost_of * share ** 2))
    budget = F.DISTANCE_BUDGET * base
    assert grown <= budget and grown > 0.95 * budget  # the budget spent, not exceeded
    got = {u: share[u[1], u[0]] for u in spans}
    assert all(np.all(share[a:b + 1, c] == got[(c, a, b)]) for c, a, b in spans)  # one share an interval
    assert got[(1, 5, 14)] == 0.0  # it does not slide
    ratio = {u: spans[u][1] * (u[2] - u[1] + 1) / spans[u][0] for u in spans}
    for u, v in ((0, 2, 9), (0, 20, 29)), ((1, 25, 34), (0, 2, 9)):
        assert got[u] / got[v] == pytest.approx(ratio[u] / ratio[v], rel=1e-9)
    assert np.all(share[~locked] == 0.0)
    assert np.all(F._shares(locked_with, average, distance, locked, slide) == share)
    # a budget that holds everything locks every interval fully
    roomy = lambda avg, bones: distance(avg, bones, each=1e6)  # noqa: E731
    assert np.all(F._shares(locked_with, average, roomy, locked, slide) == locked)


def test_a_lifting_foot_is_never_held_lower_beside_its_contact():
    # the foot leaves the floor right after its contact: the blends move it along the floor
    # only, so it is never held low where it already lifts (it would skate there)
    q, tr, down = walk(slide=0.15)
    w0 = world(q, tr)[0]
    contact = down[:, None] & np.array([[True, False]])
    w2 = world(*F.lock_feet(q, tr, PARENTS, contact, [3, 4], "Y", FPS, root_moves=False))[0]
    blend = int(round(F.BLEND_S * FPS))
    around = np.r_[20 - blend:20, 60:60 + blend]
    np.testing.assert_allclose(w2[around, 3, 1], w0[around, 3, 1], atol=1e-6 * LEG)
    assert np.abs(w2[around, 3][:, [0, 2]] - w0[around, 3][:, [0, 2]]).max() > 0.01  # moved along the floor
    w, goal, inner = F._targets(w0[:, 3], down, blend)
    assert inner[[20, 59]].max() == 0.0 and inner[20 + blend:60 - blend].min() == 1.0
    assert np.all(inner <= w) and np.abs(np.diff(inner)).max() <= 1.5 / blend



@pytest.fixture(scope="module")
def walk_sets(tmp_path_factory):
    from tests.fixtures import realdata

    d = tmp_path_factory.mktemp("walks")
    return {"walker_30fps": realdata.walker_30fps(d / "w"),
            "walk100_60fps": realdata.skeleton_100_joints_60fps(d / "h")}


def _run(paths, **kw):
    from pathlib import Path

    from addon.core.bvh import read_bvh
    from addon.core.options import AverageOptions
    from addon.core.prepare import average_recordings
    from addon.core.takes import take_from_bvh

    takes = [take_from_bvh(read_bvh(p), name=Path(p).stem) for p in paths]
    return average_recordings(takes, AverageOptions(**kw).validated())


def _world(prep, quats, positions, joints):
    local = np.repeat(prep.takes[0].offsets[None], len(quats), axis=0)
    if positions is not None:
        local[:, joints] = positions
    return forward_kinematics(prep.takes[0].parents, quats, local)[0]


def _knee_step(prep, world):
    t0 = prep.takes[0]
    return np.abs(np.diff(F.knee_angles(world, F.legs(t0.parents, F.foot_joints(t0.bones))), axis=0)).max()


def _step(p):
    return np.linalg.norm(np.diff(p, axis=0), axis=-1).max()


@pytest.mark.parametrize("backend", ["numpy", "auto"])
@pytest.mark.parametrize("name", ["walker_30fps", "walk100_60fps"])
def test_on_the_walks_the_root_has_no_steps_and_locking_skates_less(walk_sets, name, backend):
    prep, res = _run(walk_sets[name], backend=backend, feet="lock")
    t0 = prep.takes[0]
    hips = F.hips_joint(t0.bones, t0.parents, F.foot_joints(t0.bones))
    worlds = [_world(prep, t.quats, t.positions[:, prep.position_joints], prep.position_joints) for t in prep.takes]
    takes = max(_step(w[:, hips]) for w in worlds)
    assert _step(_world(prep, res.raw, res.positions_raw, res.position_joints)[:, hips]) <= 1.5 * takes
    locked = _world(prep, res.smoothed, res.positions_smoothed, res.position_joints)
    assert _step(locked[:, hips]) <= 1.2 * takes
    # no knee angle step larger than the largest of any take
    assert _knee_step(prep, locked) <= max(_knee_step(prep, w) for w in worlds) + 1e-9
    feet = json.loads(json.dumps(res.to_metrics()))["feet"]
    assert feet["up"] == "Y" and "LeftFoot" in feet["joints"]
    ratios = feet["skating_ratio"]
    assert ratios["average"] <= np.median(list(ratios["takes"].values()))
    for intervals in feet["contacts"]["takes"].values():
        for spans in intervals.values():
            assert all(0 <= s <= e <= (res.frames + 5) / prep.fps for s, e in spans)


def test_the_report_draws_the_contact_timeline(walk_sets):
    from addon.report.data import ReportData
    from addon.report.sections.feet import feet

    _prep, res = _run(walk_sets["walker_30fps"], feet="lock")
    d = ReportData.from_result(res)
    html = feet(d)
    assert html.startswith('<section id="feet">') and "Skating ratio" in html
    drawn = html.count("<rect ")
    c = res.feet["contacts"]
    want = sum(len(iv) for foot in res.feet["joints"] for iv in
               [*(c["takes"][t][foot] for t in res.take_names), c["average"][foot], c["locked"][foot]])
    assert drawn == want > 0
    res.feet = None
    assert feet(ReportData.from_result(res)) == ""


def test_a_foot_joint_that_is_no_bone_is_said_before_averaging():
    from addon.core import average_takes

    q = np.zeros((4, 2, 4))
    q[..., 0] = 1.0
    with pytest.raises(ValueError, match="^foot-joints: no joint named 'Toe'$"):
        average_takes([q, q], bone_names=["Hips", "LeftFoot"], foot_joints="LeftFoot, Toe",
                      should_stop=lambda: pytest.fail("averaged first"))
