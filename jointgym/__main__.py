"""``python -m jointgym``: the ``jointgym`` command (``jointgym.cli``)."""

import sys

from jointgym.cli import main

if __name__ == "__main__":
    sys.exit(main())
