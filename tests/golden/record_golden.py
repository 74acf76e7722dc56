"""Record the golden values of ``golden_runs.py`` (only for an intended change of results).

Run from the repository root: ``.venv/bin/python tests/golden/record_golden.py``. A change of
the golden values must be stated in the commit that makes it and, when a user can see it in an
env's dynamics, reward or observation, in that env's version history.
"""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
sys.path.insert(0, str(Path(__file__).parent.parent))
import cpu_kernels  # before numpy: the values are recorded with pinned kernels

cpu_kernels.pin()

import golden_runs as g  # noqa: E402
import numpy as np  # noqa: E402


def main() -> None:
    g.GOLDEN_DIR.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        rows = g.evaluate_rows(Path(tmp) / "evaluate")
        g.EVALUATE_FILE.write_text(json.dumps(rows, indent=1, sort_keys=True) + "\n")
        rows = g.compare_rows(Path(tmp) / "compare", Path(tmp))
        g.COMPARE_FILE.write_text(json.dumps(rows, indent=1, sort_keys=True) + "\n")
    np.savez_compressed(g.TRAJECTORY_FILE, **g.trajectories())
    print(f"wrote {g.EVALUATE_FILE}, {g.COMPARE_FILE}, {g.TRAJECTORY_FILE}")


if __name__ == "__main__":
    main()
