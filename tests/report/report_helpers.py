"""Test helpers for the report: a synthetic AverageResult, a strict HTML tree and a PNG decoder."""
from __future__ import annotations

import math
import re
import struct
import zlib
from dataclasses import dataclass, field
from html.parser import HTMLParser

import numpy as np

from addon.core.rotations import euler_to_quat

KARATE_BONES = ["Hips", "LeftThigh", "LeftLeg", "LeftFoot", "RightThigh", "RightLeg",
                "RightFoot", "SpineLow", "SpineMid", "Chest", "LeftShoulder", "LeftArm",
                "LeftForearm", "LeftHand", "RightShoulder", "RightArm", "RightForearm",
                "RightHand", "Neck", "Head"]


@dataclass
class FakeResult:
    """The documented AverageResult fields (docs/CONTRACTS.md), filled with synthetic data."""
    raw: np.ndarray
    smoothed: np.ndarray
    resampled: np.ndarray
    bone_names: list
    take_names: list
    take_lengths: list
    frames: int
    mode: str
    iterations: int
    converged: bool
    cost_history: list
    normalized_distance: np.ndarray
    normalized_distance_raw: np.ndarray
    bone_mean: np.ndarray
    bone_std: np.ndarray
    whole_body_distance: np.ndarray
    spread_deg: np.ndarray
    paths: list
    seconds: dict
    settings: dict = field(default_factory=dict)
    root_raw: object = None
    root_smoothed: object = None
    root_resampled: object = None

    def to_metrics(self) -> dict:
        def clean(a):
            a = np.asarray(a, dtype=float)
            return [clean(x) for x in a] if a.ndim > 1 else [
                float(x) if math.isfinite(x) else None for x in a]
        return {
            "mode": self.mode, "takes": list(self.take_names), "bones": list(self.bone_names),
            "frames": int(self.frames),
            "iterations": int(self.iterations), "converged": bool(self.converged),
            "normalized_distance": clean(self.normalized_distance),
            "normalized_distance_raw": clean(self.normalized_distance_raw),
            "bone_mean": clean(self.bone_mean), "bone_std": clean(self.bone_std),
            "whole_body_distance": clean(self.whole_body_distance),
            "cost_history": [float(c) for c in self.cost_history],
            "mean_distance": float(np.mean(self.normalized_distance)),
            "take_frames": [int(n) for n in self.take_lengths],
            "seconds": dict(self.seconds), "settings": dict(self.settings),
        }


def make_result(K=5, B=19, L=120, *, bones=None, converged=True, mode="per-bone", seed=0,
                wrap=False, iterations=12) -> FakeResult:
    """A synthetic result: smooth Euler motions per bone (radians, XYZ), takes = template +
    noise. With ``wrap``, bone 0's Z angle hovers around 180 degrees so that the average and
    the takes start on opposite sides of the wrap and take 0 crosses it."""
    rng = np.random.default_rng(seed)
    bones = list(bones or (KARATE_BONES * 4)[:B])
    if len(bones) > len(set(bones)):
        bones = [f"{n}{i}" if bones.count(n) > 1 else n for i, n in enumerate(bones)]
    B = len(bones)
    t = np.linspace(0, 1, L)[:, None, None]
    amp = rng.uniform(0.2, 1.2, (1, B, 3))
    phase = rng.uniform(0, 2 * np.pi, (1, B, 3))
    template = amp * np.sin(2 * np.pi * t + phase)  # (L, B, 3)
    if wrap:
        template[:, 0, 2] = np.radians(179.0) + 0.0 * t[:, 0, 0]
    takes_e = template[None] + rng.normal(0, 0.03, (K, L, B, 3))
    if wrap:
        # take 0 crosses +180 -> -180 half way; the smoothed average stays at 179 degrees.
        takes_e[0, :, 0, 2] = np.radians(np.linspace(172.0, 188.0, L))
        if K > 1:  # take 1 starts beyond the wrap (principal angle near -179)
            takes_e[1, :, 0, 2] = np.radians(181.0 + 2 * np.sin(np.linspace(0, 6, L)))
    raw_e = template + rng.normal(0, 0.02, (L, B, 3))
    q_takes = euler_to_quat(takes_e, "XYZ")
    q_raw = euler_to_quat(raw_e, "XYZ")
    q_smooth = euler_to_quat(template, "XYZ")
    nd = rng.uniform(0.1e-3, 3e-3, (K, B)) * rng.uniform(0.5, 2.0, (1, B))
    lengths = [int(L - rng.integers(0, max(L // 8, 1))) for _ in range(K)]
    lengths[0] = L
    cost = list(100.0 * np.exp(-np.arange(iterations) / 3.0) + 10.0)
    return FakeResult(
        raw=q_raw, smoothed=q_smooth, resampled=q_takes, bone_names=bones,
        take_names=[f"take_{k:02d}.bvh" for k in range(K)], take_lengths=lengths, frames=L,
        mode=mode, iterations=iterations, converged=converged, cost_history=cost,
        normalized_distance=nd, normalized_distance_raw=nd * 1.1,
        bone_mean=nd.mean(axis=0), bone_std=nd.std(axis=0),
        whole_body_distance=nd.mean(axis=1) * 1.05,
        spread_deg=np.abs(rng.normal(3, 2, (L, B))),
        paths=[np.stack([np.arange(L), np.arange(L)], axis=1) for _ in range(K)],
        seconds={"resample": 0.0123, "dba": 1.5, "smoothing": 0.25, "measures": 0.3},
        settings={"iterations": 100, "tolerance": 1e-5, "window": 10, "init": "medoid"})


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


# ----------------------------------------------------------------------------- PNG

def decode_png(data: bytes) -> np.ndarray:
    """RGB(A) 8-bit non-interlaced PNG -> (H, W, C) uint8 array (stdlib zlib + numpy)."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
    pos, idat, hdr = 8, [], None
    while pos < len(data):
        n, kind = struct.unpack(">I4s", data[pos:pos + 8])
        chunk = data[pos + 8:pos + 8 + n]
        pos += 12 + n
        if kind == b"IHDR":
            hdr = struct.unpack(">IIBBBBB", chunk)
        elif kind == b"IDAT":
            idat.append(chunk)
        elif kind == b"IEND":
            break
    w, h, depth, ctype, _, _, interlace = hdr
    assert depth == 8 and interlace == 0 and ctype in (0, 2, 4, 6), hdr
    ch = {0: 1, 2: 3, 4: 2, 6: 4}[ctype]
    raw = np.frombuffer(zlib.decompress(b"".join(idat)), dtype=np.uint8)
    rows = raw[: h * (1 + w * ch)].reshape(h, 1 + w * ch)
    filt = rows[:, 0].astype(np.int32)
    assert filt.max(initial=0) <= 4, "bad PNG filter"
    line = rows[:, 1:].reshape(h, w, ch).astype(np.int32)
    out = np.zeros((h + 1, w + 1, ch), dtype=np.int32)  # one zero row/column of padding
    # Pixel (y, x) depends on (y, x-1), (y-1, x), (y-1, x-1): decode anti-diagonals at once.
    for d in range(h + w - 1):
        ys = np.arange(max(0, d - w + 1), min(h - 1, d) + 1)
        xs = d - ys
        a = out[ys + 1, xs]
        b = out[ys, xs + 1]
        c = out[ys, xs]
        f = filt[ys][:, None]
        p = a + b - c
        pa, pb, pc = np.abs(p - a), np.abs(p - b), np.abs(p - c)
        paeth = np.where((pa <= pb) & (pa <= pc), a, np.where(pb <= pc, b, c))
        pred = np.select([f == 1, f == 2, f == 3, f == 4], [a, b, (a + b) >> 1, paeth], 0)
        out[ys + 1, xs + 1] = (line[ys, xs] + pred) & 0xFF
    return out[1:, 1:].astype(np.uint8)
