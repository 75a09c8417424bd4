"""Writes the reference summary.json files of tests/test_summary.py.

They were written once by the summary as it was built before the typed record
(a dict assembled in rrr_pin/run.py, commit ba4fbcc); tests/test_summary.py checks that
today's code writes the same bytes for the same runs (timings aside). Regenerated once
when the key ``peak_tau_before_rows`` was added (every other byte unchanged, checked by
diff), and the two global cases once more when the global plans started to count the
efforts just before each row (their values changed, every key the same), and those two
once more when the global method's default solver became ``riccati`` (values moved by
~1e-8 relative, the solvers' tolerance; keys the same; every file's ``global_solver``
parameter line changed with it, nothing else); the key ``singularity`` was added to
each file by hand from a run of this script (its lines only, every other byte as it
was, checked by loading both). Rerun only to
add a case or a key, or when a method's results change on purpose (then keep only the
files of that method): ``python tests/data/summary/generate.py tests/data/summary``.
"""

import shutil
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from summary_cases import CASES  # noqa: E402

from rrr_pin.results import write_run  # noqa: E402
from rrr_pin.run import CSV_COLUMNS, run  # noqa: E402

if __name__ == "__main__":
    out = Path(sys.argv[1])
    for name, cfg in CASES.items():
        res = run(cfg)
        d = Path(tempfile.mkdtemp()) / "r"
        write_run(d, res.columns, res.summary, CSV_COLUMNS)
        shutil.copy(d / "summary.json", out / f"{name}.json")
