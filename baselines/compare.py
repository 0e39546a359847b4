"""``python -m baselines.compare``: the comparison's command line (see :mod:`baselines.experiments.cli`)."""

import sys

from baselines.experiments.cli import compare_main as main

if __name__ == "__main__":
    sys.exit(main())
