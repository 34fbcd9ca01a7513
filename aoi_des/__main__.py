"""``python -m aoi_des ...``: the same as the ``aoi-des`` command."""

import sys

from aoi_des.cli.main import main

if __name__ == "__main__":
    sys.exit(main())
