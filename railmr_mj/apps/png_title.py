"""A title strip on a PNG: the name of the view a one-view screenshot shows.

One job: Rerun saves a maximised view without its title bar, so ``railmr view --view NAME``
would give a plot with no title; :func:`add_title` puts the view's name above the image, in the
viewer's colours.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

from PIL import Image, ImageDraw, ImageFont

__all__ = ["add_title", "TITLE_HEIGHT"]

TITLE_HEIGHT = 36  # px, the strip above the image
_BACKGROUND = (18, 18, 18)  # the viewer's panel colour
_TEXT = (230, 230, 230)


def _font(size: int) -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    """DejaVu Sans, which matplotlib (a dependency) ships and which has the units' glyphs (², ×,
    −); Pillow's own font (no superscripts) if it is missing. Found without importing matplotlib."""
    spec = importlib.util.find_spec("matplotlib")
    if spec is not None and spec.origin is not None:
        ttf = Path(spec.origin).parent / "mpl-data" / "fonts" / "ttf" / "DejaVuSans.ttf"
        if ttf.is_file():
            return ImageFont.truetype(str(ttf), size)
    return ImageFont.load_default(size=size)


def add_title(png: str | Path, title: str) -> Path:
    """Rewrite ``png`` with ``title`` on a strip above it (TITLE_HEIGHT px taller); returns its path."""
    path = Path(png)
    with Image.open(path) as shot:
        image = shot.convert("RGB")
    out = Image.new("RGB", (image.width, image.height + TITLE_HEIGHT), _BACKGROUND)
    out.paste(image, (0, TITLE_HEIGHT))
    font = _font(18)
    ImageDraw.Draw(out).text((10, TITLE_HEIGHT // 2), title, fill=_TEXT, font=font, anchor="lm")
    out.save(path)
    return path
