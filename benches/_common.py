"""What the benchmark scripts share: the JSON they print, and the dense-LU flop count.

The scripts run as ``python benches/bench_x.py [out.json]``, so this module is
imported from the script's own folder.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path


def emit(result: dict) -> None:
    """Print ``result`` as JSON on stdout and, when the script was given a path
    (``argv[1]``), write it there too."""
    text = json.dumps(result, indent=2)
    print(text)
    if len(sys.argv) > 1:
        Path(sys.argv[1]).write_text(text + "\n")


def lu_flops(n: int) -> float:
    """Real floating-point operations of a complex LU of order ``n`` and one solve:
    8/3 n^3 + 8 n^2."""
    return 8.0 / 3.0 * n ** 3 + 8.0 * n ** 2
