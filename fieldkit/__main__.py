"""``python -m fieldkit``: the ``fieldkit`` command (:func:`fieldkit.cli.main`)."""

import sys

from fieldkit.cli import main

if __name__ == "__main__":
    sys.exit(main())
