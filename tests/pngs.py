"""The tests' PNG decoder (the product only writes PNGs)."""
import struct
import zlib
from pathlib import Path

import numpy as np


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


def read_png(path) -> np.ndarray:
    """The PNG file at ``path`` as ``(H, W, C)`` uint8."""
    return decode_png(Path(path).read_bytes())
