"""``python -m taichi_dem``: the ``taichi-dem`` command line (see :mod:`taichi_dem.cli`)."""
import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
