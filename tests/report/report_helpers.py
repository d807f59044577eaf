"""Test helpers for the report: real AverageResults of synthetic takes, a strict HTML tree and a
PNG decoder."""
from __future__ import annotations

import re
from html.parser import HTMLParser

import numpy as np

from addon.core import AverageResult, average_takes
from addon.core.rotations import euler_to_quat

KARATE_BONES = ["Hips", "LeftThigh", "LeftLeg", "LeftFoot", "RightThigh", "RightLeg",
                "RightFoot", "SpineLow", "SpineMid", "Chest", "LeftShoulder", "LeftArm",
                "LeftForearm", "LeftHand", "RightShoulder", "RightArm", "RightForearm",
                "RightHand", "Neck", "Head"]


def synthetic_takes(K, B, L, *, seed=0, wrap=False, noise=0.03):
    """K takes of one motion: Euler angles (radians, order XYZ) ``template + noise`` as
    quaternions ``[(T_k, B, 4)]``, with root paths ``[(T_k, 3)]``. Take 0 has ``L`` frames, the
    others up to ``L // 8`` fewer, each one's timing stretched to its length.

    With ``wrap``, bone 0's Z angle hovers around 180 degrees: take 0 goes from 172 to 188
    (crossing the wrap half way) and take 1 starts beyond it (principal angle near -179)."""
    rng = np.random.default_rng(seed)
    amp = rng.uniform(0.2, 1.2, (1, B, 3))
    phase = rng.uniform(0, 2 * np.pi, (1, B, 3))
    lengths = [L] + [int(L - rng.integers(0, max(L // 8, 1))) for _ in range(K - 1)]
    quats, roots = [], []
    for k, n in enumerate(lengths):
        t = np.linspace(0, 1, n)[:, None, None]
        e = amp * np.sin(2 * np.pi * t + phase) + rng.normal(0, noise, (n, B, 3))
        if wrap:
            e[:, 0, 2] = np.radians(179.0) + rng.normal(0, noise, n)
            if k == 0:
                e[:, 0, 2] = np.radians(np.linspace(172.0, 188.0, n))
            elif k == 1:
                e[:, 0, 2] = np.radians(181.0 + 2 * np.sin(np.linspace(0, 6, n)))
        quats.append(euler_to_quat(e, "XYZ"))
        roots.append(np.concatenate([np.sin(2 * np.pi * t[:, 0]), np.zeros((n, 1)), t[:, 0]],
                                    axis=1))
    return quats, roots


def make_result(K=5, B=19, L=120, *, bones=None, converged=True, mode="per-bone", seed=0,
                wrap=False, iterations=12, **options) -> AverageResult:
    """A real run: ``average_takes`` on :func:`synthetic_takes` (take names ``take_00.bvh``...).

    ``converged=True`` runs up to ``iterations`` with the default tolerance, ``converged=False``
    with tolerance 0 (use few iterations: DBA also stops at a fixed point); either checks that
    the run came out so. ``converged=None`` takes what comes. ``options`` go to
    ``average_takes`` (``band=``, ...)."""
    bones = list(bones or (KARATE_BONES * 4)[:B])
    if len(bones) > len(set(bones)):
        bones = [f"{n}{i}" if bones.count(n) > 1 else n for i, n in enumerate(bones)]
    quats, roots = synthetic_takes(K, len(bones), L, seed=seed, wrap=wrap)
    if converged is False:
        options.setdefault("tolerance", 0.0)
    result = average_takes(quats, root_positions=roots, bone_names=bones, mode=mode,
                           iterations=iterations, take_names=[f"take_{k:02d}.bvh" for k in range(K)],
                           **options)
    if converged is not None and result.converged != converged:
        raise AssertionError(f"synthetic run: converged={result.converged} after "
                             f"{result.iterations} iterations, wanted {converged}")
    return result


def large_result(K=10, B=100, L=500, seed=0) -> AverageResult:
    """A real run of ``K`` takes x ``B`` bones x ``L`` frames, made quickly: DBA starts from the
    first take and runs one iteration, DTW in a 5 % band."""
    quats, roots = synthetic_takes(K, B, L, seed=seed, noise=0.01)
    return average_takes(quats, root_positions=roots, bone_names=[f"Bone{b:03d}" for b in range(B)],
                         take_names=[f"take_{k:02d}.bvh" for k in range(K)], iterations=1,
                         init="first", band=0.05)


# ----------------------------------------------------------------------------- HTML tree

VOID = {"area", "base", "br", "col", "embed", "hr", "img", "input", "link", "meta", "source",
        "track", "wbr"}


class Node:
    def __init__(self, tag, attrs, parent=None):
        self.tag, self.attrs, self.parent = tag, dict(attrs), parent
        self.children, self.text_parts = [], []

    @property
    def text(self) -> str:
        return "".join(self.text_parts) + "".join(c.text for c in self.children)

    def own_text(self) -> str:
        return "".join(self.text_parts)

    def classes(self):
        return (self.attrs.get("class") or "").split()

    def iter(self):
        yield self
        for c in self.children:
            yield from c.iter()

    def find_all(self, tag=None, cls=None, **attrs):
        out = []
        for n in self.iter():
            if tag and n.tag != tag:
                continue
            if cls and cls not in n.classes():
                continue
            if any(n.attrs.get(k.replace("_", "-")) != v for k, v in attrs.items()):
                continue
            out.append(n)
        return out

    def find(self, tag=None, cls=None, **attrs):
        found = self.find_all(tag, cls, **attrs)
        return found[0] if found else None

    def child_text(self, tag):
        """Text of the first direct child ``tag`` (e.g. an SVG element's <title>)."""
        for c in self.children:
            if c.tag == tag:
                return c.text
        return None


class StrictTree(HTMLParser):
    """Builds a tree and fails on any unbalanced or mismatched tag."""

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.root = Node("#root", {})
        self.cur = self.root
        self.errors = []

    def handle_starttag(self, tag, attrs):
        node = Node(tag, attrs, self.cur)
        self.cur.children.append(node)
        if tag not in VOID:
            self.cur = node

    def handle_startendtag(self, tag, attrs):
        self.cur.children.append(Node(tag, attrs, self.cur))

    def handle_endtag(self, tag):
        if tag in VOID:
            self.errors.append(f"end tag for void element {tag}")
            return
        if self.cur.tag != tag:
            self.errors.append(f"</{tag}> closes <{self.cur.tag}> at {self.getpos()}")
            return
        self.cur = self.cur.parent

    def handle_data(self, data):
        self.cur.text_parts.append(data)


def parse_html(text: str) -> Node:
    p = StrictTree()
    p.feed(text)
    p.close()
    assert not p.errors, p.errors[:5]
    assert p.cur is p.root, f"unclosed <{p.cur.tag}>"
    return p.root


def polyline_points(node):
    pts = (node.attrs.get("points") or "").split()
    return [tuple(float(v) for v in p.split(",")) for p in pts]


def plot_values(svg: Node, poly: Node):
    """(frames, degrees) of a polyline, converted back with the plot's exposed scale."""
    x0, xs = float(svg.attrs["data-x0"]), float(svg.attrs["data-xscale"])
    y0, ys = float(svg.attrs["data-y0"]), float(svg.attrs["data-yscale"])
    pts = polyline_points(poly)
    return [(px - x0) / xs for px, _ in pts], [(y0 - py) / ys for _, py in pts]


NAN_RE = re.compile(r"\b(nan|inf|infinity)\b", re.IGNORECASE)
