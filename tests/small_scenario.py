"""The small scenario the end-to-end tests share: the 3-car train on 80 m of track over
the soft half-space, two receivers, 4-63 Hz: the whole chain in a few seconds."""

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
criteria = ["iso2631_1989", "fta", "din4150", "vdv", "iso2631_wm"]
"""
