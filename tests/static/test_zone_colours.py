"""The canvas's colours stay apart for people with protanopia and deuteranopia.

The colours are read from static/js/canvas.js (COLORS), the translucent zones composited
over the floor as the canvas paints them (social, then personal on top; cones over the
floor and over a social space), then each is passed through the Machado et al. (2009)
dichromacy matrices (severity 1) and neighbouring colours are compared by CIEDE2000.
A ΔE00 of about 2 is a just-noticeable difference; every pair must be >= 10 (different at
a glance) for normal vision and both dichromacies.  (The robot's green was #2b8a3e: 9.1
from the opponents' red under deuteranopia; #2d8643 gives 11.2 under both.)
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from tests.static.colour_science import (
    DEUTERANOPIA,
    IDENTITY,
    PROTANOPIA,
    RGB,
    ciede2000,
    contrast_ratio,
    delta_e_2000,
    over,
    parse_colour,
    simulate,
)

CANVAS_JS = Path(__file__).resolve().parents[2] / "static" / "js" / "canvas.js"
VISIONS = {"normal": IDENTITY, "protanopia": PROTANOPIA, "deuteranopia": DEUTERANOPIA}
MIN_DELTA_E = 10.0


def canvas_colours() -> dict[str, tuple[RGB, float]]:
    block = re.search(r"COLORS = Object\.freeze\(\{(.*?)\}\)", CANVAS_JS.read_text(), re.S)
    assert block, "COLORS not found in canvas.js"
    pairs = re.findall(r'(\w+):\s*"([^"]+)"', block.group(1))
    return {name: parse_colour(value) for name, value in pairs}


def painted() -> dict[str, RGB]:
    """What the eye gets at each kind of place on the map, as the canvas paints it."""
    c = canvas_colours()
    floor = c["floor"][0]
    social = over(*c["social"], floor)
    personal = over(*c["personal"], social)
    return {
        "floor": floor,
        "social space": social,
        "personal space": personal,
        "cone": over(*c["cone"], floor),
        "cone over social space": over(*c["cone"], social),
        "cone over personal space": over(*c["cone"], personal),
        "robot": c["robot"][0],
        "opponent ring": c["opponent"][0],
        "pedestrian": c["pedestrian"][0],
    }


# Colours that meet on the map: each zone's edge, a cone crossing the spaces, the robot in
# its personal space beside a ringed opponent, a pedestrian in its own.
NEIGHBOURS = [
    ("floor", "social space"),
    ("social space", "personal space"),
    ("floor", "cone"),
    ("social space", "cone over social space"),
    ("cone", "cone over social space"),
    ("personal space", "cone over personal space"),
    ("cone over social space", "cone over personal space"),
    ("robot", "personal space"),
    ("robot", "cone over personal space"),
    ("robot", "floor"),
    ("robot", "opponent ring"),
    ("pedestrian", "personal space"),
    ("pedestrian", "floor"),
    ("opponent ring", "pedestrian"),
    ("opponent ring", "personal space"),
    ("opponent ring", "social space"),
    ("opponent ring", "floor"),
]


def differences(vision: str) -> dict[tuple[str, str], float]:
    """CIEDE2000 of each pair of NEIGHBOURS as someone with ``vision`` sees them."""
    seen = {name: simulate(rgb, VISIONS[vision]) for name, rgb in painted().items()}
    return {(a, b): delta_e_2000(seen[a], seen[b]) for a, b in NEIGHBOURS}


@pytest.mark.parametrize("vision", list(VISIONS))
def test_neighbouring_map_colours_differ_at_a_glance(vision: str) -> None:
    found = differences(vision)
    close = {pair: round(d, 1) for pair, d in found.items() if d < MIN_DELTA_E}
    assert close == {}, (vision, close)


def test_the_simulation_and_the_distance_are_the_published_ones() -> None:
    # Sharma, Wu & Dalal (2005), test pairs 1, 7, 17 and 25.
    assert ciede2000((50, 2.6772, -79.7751), (50, 0, -82.7485)) == pytest.approx(2.0425, abs=1e-4)
    assert ciede2000((50, 0, 0), (50, -1, 2)) == pytest.approx(2.3669, abs=1e-4)
    assert ciede2000((50, 2.5, 0), (73, 25, -18)) == pytest.approx(27.1492, abs=1e-4)
    assert ciede2000((60.2574, -34.0099, 36.2677), (60.4626, -34.1751, 39.4387)) == pytest.approx(
        1.2644, abs=1e-4
    )
    # Dichromats confuse pure red and green far more than trichromats do, and the matrices
    # leave greys grey.
    red, green, grey = (255.0, 0.0, 0.0), (0.0, 160.0, 0.0), (128.0, 128.0, 128.0)
    assert delta_e_2000(red, green) > 70
    for matrix in (PROTANOPIA, DEUTERANOPIA):
        assert delta_e_2000(simulate(red, matrix), simulate(green, matrix)) < 35
        assert simulate(grey, matrix) == pytest.approx(grey, abs=0.6)
    assert contrast_ratio((0, 0, 0), (255, 255, 255)) == pytest.approx(21)
    assert contrast_ratio((119, 119, 119), (255, 255, 255)) == pytest.approx(4.48, abs=0.01)
