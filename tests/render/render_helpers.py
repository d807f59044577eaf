"""Pixel measures of renders."""
import functools

import numpy as np


def figure_mask(img):
    """Pixels of the average's orange body: red well above green and blue."""
    px = img[..., :3].astype(int)
    r, g, b = px[..., 0], px[..., 1], px[..., 2]
    return (r > g + 35) & (r > b + 70)


def ghost_mask(img):
    """Pixels tinted by a take ghost: blue/green well above red."""
    px = img[..., :3].astype(int)
    r, g, b = px[..., 0], px[..., 1], px[..., 2]
    return (np.maximum(g, b) > r + 25)


def mean_abs_diff(a, b):
    return float(np.abs(a[..., :3].astype(float) - b[..., :3].astype(float)).mean())


def height_share(mask):
    """The height of the mask's box over the image's height (0 for an empty mask)."""
    rows = np.nonzero(mask.any(axis=1))[0]
    return float(rows.max() - rows.min() + 1) / mask.shape[0] if len(rows) else 0.0


def component_sizes(mask):
    """Pixel counts of the 4-connected parts of ``mask``, largest first."""
    todo = set(zip(*np.nonzero(mask)))
    sizes = []
    while todo:
        stack, n = [todo.pop()], 0
        while stack:
            y, x = stack.pop()
            n += 1
            for q in ((y + 1, x), (y - 1, x), (y, x + 1), (y, x - 1)):
                if q in todo:
                    todo.remove(q)
                    stack.append(q)
        sizes.append(n)
    return sorted(sizes, reverse=True)


@functools.lru_cache(maxsize=256)
def pixels(path):
    """``(H, W, 3)`` uint8 pixels of a rendered PNG (top row first), read once through
    Blender's loader, as the contact sheet reads them."""
    from addon.blender.render.kick_frames import image_pixels
    return image_pixels(path)
