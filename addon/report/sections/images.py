"""Key frames: renders passed to the report, embedded as ``data:`` URIs when small enough."""
from __future__ import annotations

import base64
from pathlib import Path

from ..format import esc

IMAGE_INLINE_MAX = 1_500_000  # bytes; larger images are linked, relative to the page

MIME = {".png": "image/png", ".jpg": "image/jpeg", ".jpeg": "image/jpeg",
        ".gif": "image/gif", ".webp": "image/webp", ".svg": "image/svg+xml"}


def image_src(out_dir: Path, p) -> tuple:
    """``(src, name)`` of image ``p`` (relative to ``out_dir`` or absolute): a ``data:`` URI, a
    path relative to the page (or a file URI outside its folder), or None when it is missing."""
    path = Path(p)
    full = path if path.is_absolute() else out_dir / path
    if not full.is_file():
        return None, path.name
    mime = MIME.get(full.suffix.lower(), "application/octet-stream")
    if full.stat().st_size <= IMAGE_INLINE_MAX:
        data = base64.b64encode(full.read_bytes()).decode("ascii")
        return f"data:{mime};base64,{data}", path.name
    try:
        rel = full.resolve().relative_to(out_dir.resolve()).as_posix()
    except ValueError:
        rel = full.resolve().as_uri()
    return rel, path.name


def images(out_dir: Path, paths) -> str:
    """The "Key frames" gallery; empty when there are no images."""
    if not paths:
        return ""
    figs = []
    for p in paths:
        src, name = image_src(out_dir, p)
        caption = esc(Path(name).stem.replace("_", " "))
        if src is None:
            figs.append(f'<figure class="missing"><div class="muted">image not found: '
                        f'{esc(name)}</div><figcaption>{caption}</figcaption></figure>')
        else:
            figs.append(f'<figure><img src="{esc(src)}" alt="{caption}" loading="lazy" />'
                        f'<figcaption>{caption}</figcaption></figure>')
    return ('<section id="images"><h2>Key frames</h2><p class="help">Renders of the average '
            f'(and the takes).</p><div class="gallery">{"".join(figs)}</div></section>')
