"""``python -m ortho_gym.cli``: the same as ``ortho-gym``."""

import sys

from . import main

if __name__ == "__main__":
    sys.exit(main())
