"""Terminal and picture previews of an RGB image, with optional object labels (no Textual: the TUI reuses it).

`half_block_lines` turns an image into rich `Text` lines of ``▀`` cells: the foreground paints the upper pixel
and the background the lower one, so a terminal cell (about twice as tall as wide) shows two square pixels.
`annotate_png` draws labels at pixel positions with OpenCV for ``lpmtool scenes show --png``.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
from rich.color import Color
from rich.style import Style
from rich.text import Text

UPPER_HALF = "\u2580"


def _resize(rgb: np.ndarray, width: int) -> np.ndarray:
    import cv2

    h, w = rgb.shape[:2]
    rows = max(2, int(round(width * h / w / 2)) * 2)
    return cv2.resize(np.ascontiguousarray(rgb), (width, rows), interpolation=cv2.INTER_AREA)


def half_block_lines(rgb: np.ndarray, width: int = 80,
                     labels: Mapping[str, tuple[float, float]] | None = None) -> list[Text]:
    """The image as ``ceil(height/2)`` lines of `width` cells; `labels` maps text to (column, row) pixels.

    A label is written over the cells starting at its position (shifted left to stay inside the line), in bold
    black on white so it reads on any colour.
    """
    if width < 4:
        raise ValueError("width must be at least 4 cells")
    small = _resize(rgb, width)
    lines: list[Text] = []
    cells: list[list[Style]] = []
    for r in range(0, small.shape[0], 2):
        row_styles = []
        for c in range(width):
            top, bottom = small[r, c], small[r + 1, c]
            row_styles.append(Style(color=Color.from_rgb(*map(int, top)),
                                    bgcolor=Color.from_rgb(*map(int, bottom))))
        cells.append(row_styles)
    chars = [[UPPER_HALF] * width for _ in cells]
    label_style = Style(color="black", bgcolor="white", bold=True)
    if labels:
        sx = width / rgb.shape[1]
        sy = len(cells) / rgb.shape[0]
        for text, (col, row) in labels.items():
            line = min(len(cells) - 1, max(0, int(row * sy)))
            start = int(col * sx) - len(text) // 2
            start = min(max(0, start), max(0, width - len(text)))
            for k, ch in enumerate(text[: width]):
                chars[line][start + k] = ch
                cells[line][start + k] = label_style
    for row_chars, row_styles in zip(chars, cells, strict=True):
        line = Text()
        for ch, style in zip(row_chars, row_styles, strict=True):
            line.append(ch, style)
        lines.append(line)
    return lines


def annotate_png(rgb: np.ndarray, labels: Mapping[str, tuple[float, float]], path: Path | str,
                 scale: int = 1) -> Path:
    """Write `rgb` as PNG with each label drawn centred on its (column, row) pixel position."""
    import cv2

    img = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2BGR)
    if scale != 1:
        img = cv2.resize(img, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)
    font, size = cv2.FONT_HERSHEY_SIMPLEX, 0.45 * scale
    for text, (col, row) in labels.items():
        (tw, th), _ = cv2.getTextSize(text, font, size, 1)
        org = (int(col * scale - tw / 2), int(row * scale + th / 2))
        cv2.putText(img, text, org, font, size, (0, 0, 0), 3, cv2.LINE_AA)
        cv2.putText(img, text, org, font, size, (255, 255, 255), 1, cv2.LINE_AA)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(out), img):
        raise OSError(f"could not write {out}")
    return out
