"""Write the scenario reference page to standard output.

    python -m railvib.scenario.reference > docs/scenario-reference.md

(:func:`railvib.scenario.docs.reference_markdown`; a test checks that the committed
page is current.)
"""

from __future__ import annotations

import sys

from railvib.scenario.docs import reference_markdown


def main() -> None:
    """Print the page."""
    sys.stdout.write(reference_markdown())


if __name__ == "__main__":
    main()
