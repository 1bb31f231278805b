"""Text burned into rendered frames (the operator display's status in videos).

MuJoCo's ``Renderer`` has no text overlay, so the two status columns of
:func:`wbmpc.teleop.display.status_text` are drawn by matplotlib's Agg canvas
(no window, no pyplot) into an RGBA patch, which is alpha-blended onto the frame's
top-left corner. The patch is cached per text: the status changes once per command
cycle (150 ms), so a 25 fps video renders it about every fourth frame.
"""

from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

FONT_SIZE = 9.0  # points at 100 dpi
BACKGROUND = (0.0, 0.0, 0.0, 0.55)  # RGBA of the box behind the text


def text_patch(left: str, right: str, width: int, font_size: float = FONT_SIZE) -> np.ndarray:
    """An RGBA uint8 patch (h, ``width``, 4) with the two columns on a translucent box."""
    lines = max(left.count("\n"), right.count("\n")) + 1
    line_px = font_size * 100.0 / 72.0 * 1.35
    height = int(np.ceil(lines * line_px + 8))
    figure = Figure(figsize=(width / 100.0, height / 100.0), dpi=100)
    figure.patch.set_facecolor(BACKGROUND)  # the frame shows through the box
    canvas = FigureCanvasAgg(figure)
    style = dict(fontsize=font_size, family="monospace", va="top", color="white")
    top = 1.0 - 4.0 / height
    figure.text(6.0 / width, top, left, ha="left", weight="bold", **style)
    label = max((len(x) for x in left.split("\n")), default=0)  # monospace: 0.6 em a char
    column = 6.0 + (label + 2) * 0.6 * font_size * 100.0 / 72.0  # bold labels run wider
    figure.text(column / width, top, right, ha="left", **style)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba()).copy()


def blend(frame: np.ndarray, patch: np.ndarray, x: int = 0, y: int = 0) -> np.ndarray:
    """``frame`` (h, w, 3) uint8 with ``patch`` (RGBA) alpha-blended at (x, y), in place."""
    h = min(patch.shape[0], frame.shape[0] - y)
    w = min(patch.shape[1], frame.shape[1] - x)
    if h <= 0 or w <= 0:
        return frame
    region = frame[y : y + h, x : x + w].astype(np.float32)
    rgba = patch[:h, :w].astype(np.float32)
    alpha = rgba[..., 3:4] / 255.0
    frame[y : y + h, x : x + w] = (rgba[..., :3] * alpha + region * (1.0 - alpha)).astype(np.uint8)
    return frame


class TextOverlay:
    """Burns two text columns onto frames, re-rendering the patch only on new text."""

    def __init__(self, width: int, font_size: float = FONT_SIZE):
        self.width, self.font_size = width, font_size
        self._key: tuple[str, str] | None = None
        self._patch: np.ndarray | None = None
        self.renders = 0

    def burn(self, frame: np.ndarray, left: str, right: str) -> np.ndarray:
        if (left, right) != self._key:
            self._key = (left, right)
            self._patch = text_patch(left, right, self.width, self.font_size)
            self.renders += 1
        assert self._patch is not None
        return blend(frame, self._patch)
