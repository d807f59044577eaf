"""PNG writer, bitmap font and contact sheet, numpy + stdlib only; arrays are
``(H, W, C)`` uint8, row 0 at the top, C = 3 (RGB) or 4 (RGBA).
"""
from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np

from ...core.atomic import write_bytes

_SIG = b"\x89PNG\r\n\x1a\n"


def write_png(path, pixels) -> Path:
    """Write ``(H, W, 3|4)`` uint8 pixels (top row first) as an 8-bit PNG."""
    px = np.ascontiguousarray(pixels, dtype=np.uint8)
    h, w, c = px.shape
    raw = np.concatenate([np.zeros((h, 1), np.uint8), px.reshape(h, w * c)], 1)  # filter None

    def chunk(tag: bytes, data: bytes) -> bytes:
        return (struct.pack(">I", len(data)) + tag + data
                + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF))

    ihdr = struct.pack(">IIBBBBB", w, h, 8, 6 if c == 4 else 2, 0, 0, 0)
    return write_bytes(path, _SIG + chunk(b"IHDR", ihdr)
                       + chunk(b"IDAT", zlib.compress(raw.tobytes(), 6)) + chunk(b"IEND", b""))


# The 5x7 font of the contact sheet's labels: per glyph its character, then its 7 rows top
# down, two hex digits each (bit 4 the leftmost pixel); any other character is a blank.
_FONT = {g[0]: bytes.fromhex(g[1:]) for g in """
00e11131519110e 1040c040404040e 20e11010204081f 31f02040201110e 402060a121f0202
51f101e0101110e 60608101e11110e 71f010204080808 80e11110e11110e 90e11110f01020c
F1f10101e101010 R1e11111e141211 A0e11111f111111 M111b1515111111 E1f10101e10101f
B1e11111e11111e C0e11101010110e D1c12111111121c G0e11101711110f H1111111f111111
I0e04040404040e J0702020202120c K11121418141211 L1010101010101f N11111915131111
O0e11111111110e P1e11111e101010 Q0e11111115120d S0f10100e01011e T1f040404040404
U1111111111110e V11111111110a04 W1111111515150a X11110a040a1111 Y11110a04040404
Z1f01020408101f .00000000000c0c -0000001f000000""".split()}


def text_mask(text: str, scale: int = 2) -> np.ndarray:
    """Boolean ``(7*scale, (6*n-1)*scale)`` mask of ``text`` in the built-in 5x7 font."""
    rows = np.array([list(_FONT.get(ch, bytes(7))) for ch in text.upper()], int).reshape(-1, 7)
    bits = (rows.T[:, :, None] >> np.arange(5, -1, -1)) & 1  # a blank column, then the glyph
    mask = bits.reshape(7, -1)[:, 1:].astype(bool)
    return np.kron(mask, np.ones((scale, scale), dtype=bool)).astype(bool)


def draw_label(img: np.ndarray, text: str, x: int, y: int, scale: int = 2,
               fg=(255, 255, 255), bg=(30, 30, 30), pad: int = 3) -> None:
    """Draw ``text`` on a filled box, top-left corner at (x, y) >= 0, into the RGB ``img``
    (clipped at its right and bottom edges)."""
    mask = np.pad(text_mask(text, scale), pad)
    box = img[y:y + mask.shape[0], x:x + mask.shape[1]]
    box[:] = bg
    box[mask[:box.shape[0], :box.shape[1]]] = fg


def contact_sheet(images, labels, columns: int | None = None, gap: int = 6,
                  background=(245, 245, 245)) -> np.ndarray:
    """Tile same-sized RGB(A) images in a grid with a label on each; returns RGB uint8."""
    if not images:
        raise ValueError("contact sheet needs at least one image")
    imgs = [np.asarray(i, dtype=np.uint8)[..., :3] for i in images]
    h = max(i.shape[0] for i in imgs)
    w = max(i.shape[1] for i in imgs)
    n = len(imgs)
    cols = columns or (n if n <= 4 else (n + 1) // 2 if n <= 8 else 4)
    rows = (n + cols - 1) // cols
    sheet = np.empty((rows * h + (rows + 1) * gap, cols * w + (cols + 1) * gap, 3), np.uint8)
    sheet[:] = background
    # a 60th of the tile's side, small enough for the longest label to fit the tile's width
    longest = max(len(str(label)) for label in labels) if len(labels) else 1
    scale = max(1, min(min(h, w) // 60, (w - 12) // (6 * longest + 2)))
    for k, (img, label) in enumerate(zip(imgs, labels)):
        r, c = divmod(k, cols)
        y, x = gap + r * (h + gap), gap + c * (w + gap)
        sheet[y:y + img.shape[0], x:x + img.shape[1]] = img
        draw_label(sheet, str(label), x + 2 * scale, y + 2 * scale, scale=scale)
    return sheet
