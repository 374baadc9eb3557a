"""``python -m granmix.cli``: the same as the ``granmix`` command."""

import sys

from granmix.cli import main

if __name__ == "__main__":
    sys.exit(main())
