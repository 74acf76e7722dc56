"""``python -m ortho_gym.cli``: the same as ``ortho-gym``."""

import sys

from . import main

sys.exit(main())
