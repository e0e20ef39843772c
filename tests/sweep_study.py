"""The small study the sweep tests share: the small scenario of the end-to-end tests cut
to 4-40 Hz on 70 m of track, one receiver pair, three speeds on one ground."""

from small_scenario import SMALL

BASE = (SMALL.replace("fmax = 63.0", "fmax = 40.0").replace("track_length = 80.0", "track_length = 70.0")
        .replace("x = 40.0", "x = 35.0").replace('criteria = ["iso2631_1989", "fta", "din4150", "vdv", "iso2631_wm"]',
                                                 'criteria = ["iso2631_1989", "fta"]'))


def study_text(base_path, grid: str = '"train.speed" = [10.0, 13.9, 20.0]') -> str:
    return f'base = "{base_path}"\nname = "speeds"\n[grid]\n{grid}\n'
