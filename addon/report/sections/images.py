"""Key frames: renders passed to the report, embedded as ``data:`` URIs when small enough."""
from __future__ import annotations

import base64
from pathlib import Path

from ..format import esc
from ..page import page_link

IMAGE_INLINE_MAX = 1_500_000  # bytes; larger images are linked (page.page_link)
MIME = {".png": "image/png", ".jpg": "image/jpeg", ".jpeg": "image/jpeg",
        ".gif": "image/gif", ".webp": "image/webp", ".svg": "image/svg+xml"}


def images(out_dir: Path, paths) -> str:
    """The "Key frames" gallery of ``paths`` (relative to ``out_dir`` or absolute): an image of
    at most ``IMAGE_INLINE_MAX`` bytes embedded, a larger one linked; empty without images."""
    figs = []
    for p in map(Path, paths or []):
        full = p if p.is_absolute() else out_dir / p
        caption = esc(Path(p.name).stem.replace("_", " "))
        if not full.is_file():
            figs.append(f'<figure class="missing"><div class="muted">image not found: '
                        f'{esc(p.name)}</div><figcaption>{caption}</figcaption></figure>')
            continue
        if full.stat().st_size <= IMAGE_INLINE_MAX:
            src = (f"data:{MIME.get(full.suffix.lower(), 'application/octet-stream')};base64,"
                   f"{base64.b64encode(full.read_bytes()).decode('ascii')}")
        else:
            src = page_link(full, out_dir)
        figs.append(f'<figure><img src="{esc(src)}" alt="{caption}" loading="lazy" />'
                    f'<figcaption>{caption}</figcaption></figure>')
    if not figs:
        return ""
    return ('<section id="images"><h2>Key frames</h2><p class="help">Renders of the average '
            f'(and the takes).</p><div class="gallery">{"".join(figs)}</div></section>')
