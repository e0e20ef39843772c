"""The small scenario the end-to-end tests share: the 3-car train on 80 m of track over
the soft half-space, two receivers, 4-63 Hz: the whole chain in a few seconds."""

#: The [analysis] criteria line of SMALL (an edit that removes it leaves the default).
CRITERIA_LINE = 'criteria = ["iso2631_1989", "fta", "din4150", "vdv", "iso2631_wm"]\n'

SMALL = """
name = "small"
[train]
preset = "test_3car"
speed = 13.9
[track]
preset = "convurt"
[roughness]
preset = "ore_low"
seed = 3
[ground]
preset = "soft"
[receivers]
distances = [4.0, 10.0]
x = 40.0
[analysis]
fmin = 4.0
fmax = 63.0
dt = 2e-4
track_length = 80.0
""" + CRITERIA_LINE


def edit(*pairs: tuple[str, str], add: str = "") -> str:
    """SMALL with each (old, new) replaced once (old must occur) and ``add`` appended
    to the [analysis] section (the last one)."""
    text = SMALL
    for old, new in pairs:
        assert old in text, old
        text = text.replace(old, new, 1)
    return text + add
