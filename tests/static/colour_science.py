"""Colour arithmetic for the accessibility tests: sRGB, CIELAB (D65), CIEDE2000, WCAG
contrast, and the Machado, Oliveira & Fernandes (2009) simulation of dichromacy.

Written from the published formulas (IEC 61966-2-1 sRGB; CIE 15 CIELAB; Sharma, Wu &
Dalal 2005 for CIEDE2000; WCAG 2.x relative luminance); the Machado matrices are the
paper's severity-1.0 matrices, applied to linear RGB.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence

RGB = tuple[float, float, float]  # 0..255 per channel, sRGB encoded

PROTANOPIA = (
    (0.152286, 1.052583, -0.204868),
    (0.114503, 0.786281, 0.099216),
    (-0.003882, -0.048116, 1.051998),
)
DEUTERANOPIA = (
    (0.367322, 0.860646, -0.227968),
    (0.280085, 0.672501, 0.047413),
    (-0.011820, 0.042940, 0.968881),
)
IDENTITY = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
_XYZ = (
    (0.4124564, 0.3575761, 0.1804375),
    (0.2126729, 0.7151522, 0.0721750),
    (0.0193339, 0.1191920, 0.9503041),
)
_WHITE = tuple(sum(row) for row in _XYZ)  # D65, Y = 1


def parse_colour(text: str) -> tuple[RGB, float]:
    """``#rgb``, ``#rrggbb``, ``rgb(r, g, b)`` or ``rgba(r, g, b, a)`` -> (rgb, alpha)."""
    text = text.strip().lower()
    if text.startswith("#"):
        digits = text[1:]
        if len(digits) == 3:
            digits = "".join(d * 2 for d in digits)
        if len(digits) != 6:
            raise ValueError(f"not a colour: {text!r}")
        r, g, b = (int(digits[i : i + 2], 16) for i in (0, 2, 4))
        return (float(r), float(g), float(b)), 1.0
    match = re.fullmatch(r"rgba?\(([^)]*)\)", text)
    if not match:
        raise ValueError(f"not a colour: {text!r}")
    parts = [float(p) for p in re.split(r"[,\s/]+", match.group(1).strip()) if p]
    alpha = parts[3] if len(parts) == 4 else 1.0
    return (parts[0], parts[1], parts[2]), alpha


def over(top: RGB, alpha: float, bottom: RGB) -> RGB:
    """``top`` with opacity ``alpha`` painted over an opaque ``bottom`` (as canvas does)."""
    r, g, b = (alpha * t + (1 - alpha) * u for t, u in zip(top, bottom, strict=True))
    return (r, g, b)


def to_linear(rgb: RGB) -> RGB:
    r, g, b = (
        c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4 for c in (v / 255 for v in rgb)
    )
    return (r, g, b)


def to_srgb(linear: Sequence[float]) -> RGB:
    def encode(value: float) -> float:
        v = min(1.0, max(0.0, value))
        return 255 * (12.92 * v if v <= 0.0031308 else 1.055 * v ** (1 / 2.4) - 0.055)

    r, g, b = (encode(v) for v in linear)
    return (r, g, b)


def _apply(matrix: Sequence[Sequence[float]], vector: Sequence[float]) -> list[float]:
    return [sum(m * v for m, v in zip(row, vector, strict=True)) for row in matrix]


def simulate(rgb: RGB, matrix: Sequence[Sequence[float]]) -> RGB:
    """What a dichromat sees of ``rgb``: the Machado matrix on linear RGB, clipped."""
    return to_srgb(_apply(matrix, to_linear(rgb)))


def lab(rgb: RGB) -> tuple[float, float, float]:
    xyz = [v / w for v, w in zip(_apply(_XYZ, to_linear(rgb)), _WHITE, strict=True)]
    eps = (6 / 29) ** 3
    fx, fy, fz = (math.cbrt(t) if t > eps else t / (3 * (6 / 29) ** 2) + 4 / 29 for t in xyz)
    return 116 * fy - 16, 500 * (fx - fy), 200 * (fy - fz)


def delta_e_2000(first: RGB, second: RGB) -> float:
    """CIEDE2000 difference of two sRGB colours."""
    return ciede2000(lab(first), lab(second))


def ciede2000(first: Sequence[float], second: Sequence[float]) -> float:
    """CIEDE2000 colour difference of two CIELAB colours (kL = kC = kH = 1)."""
    l1, a1, b1 = first
    l2, a2, b2 = second
    c_mean = (math.hypot(a1, b1) + math.hypot(a2, b2)) / 2
    g = 0.5 * (1 - math.sqrt(c_mean**7 / (c_mean**7 + 25**7)))
    a1p, a2p = (1 + g) * a1, (1 + g) * a2
    c1p, c2p = math.hypot(a1p, b1), math.hypot(a2p, b2)
    h1p = math.degrees(math.atan2(b1, a1p)) % 360 if c1p else 0.0
    h2p = math.degrees(math.atan2(b2, a2p)) % 360 if c2p else 0.0
    dl, dc = l2 - l1, c2p - c1p
    dh = 0.0
    if c1p * c2p:
        dh = h2p - h1p
        dh = dh - 360 if dh > 180 else dh + 360 if dh < -180 else dh
    big_dh = 2 * math.sqrt(c1p * c2p) * math.sin(math.radians(dh / 2))
    l_mean, cp_mean = (l1 + l2) / 2, (c1p + c2p) / 2
    h_mean = h1p + h2p
    if c1p * c2p:
        if abs(h1p - h2p) <= 180:
            h_mean = (h1p + h2p) / 2
        else:
            h_mean = (h1p + h2p + 360) / 2 if h1p + h2p < 360 else (h1p + h2p - 360) / 2
    t = (
        1
        - 0.17 * math.cos(math.radians(h_mean - 30))
        + 0.24 * math.cos(math.radians(2 * h_mean))
        + 0.32 * math.cos(math.radians(3 * h_mean + 6))
        - 0.20 * math.cos(math.radians(4 * h_mean - 63))
    )
    sl = 1 + 0.015 * (l_mean - 50) ** 2 / math.sqrt(20 + (l_mean - 50) ** 2)
    sc = 1 + 0.045 * cp_mean
    sh = 1 + 0.015 * cp_mean * t
    rt = (
        -2
        * math.sqrt(cp_mean**7 / (cp_mean**7 + 25**7))
        * math.sin(math.radians(60 * math.exp(-(((h_mean - 275) / 25) ** 2))))
    )
    return math.sqrt(
        (dl / sl) ** 2 + (dc / sc) ** 2 + (big_dh / sh) ** 2 + rt * (dc / sc) * (big_dh / sh)
    )


def relative_luminance(rgb: RGB) -> float:
    r, g, b = to_linear(rgb)
    return 0.2126 * r + 0.7152 * g + 0.0722 * b


def contrast_ratio(first: RGB, second: RGB) -> float:
    """WCAG 2.x contrast ratio, 1 to 21."""
    hi, lo = sorted((relative_luminance(first), relative_luminance(second)), reverse=True)
    return (hi + 0.05) / (lo + 0.05)
