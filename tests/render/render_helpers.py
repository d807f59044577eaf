"""Pixel measures of renders (numpy only)."""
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
