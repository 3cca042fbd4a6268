"""``python -m rfx.sweep FILE``: runs a sweep from the shell (see :func:`rfx.sweep`)."""

import sys

from rfx._sweep import main

if __name__ == "__main__":
    sys.exit(main())
