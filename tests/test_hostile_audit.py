"""scripts/hostile_audit.py, the issue's 21 hostile cases through the console script, run
whole so that it cannot rot: each case's exit statuses are the documented ones and the
audit's own verdict holds (nothing written by a refusal, the message's content, the
time and memory bounds of cases 11 and 12)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("ezdxf")
pytest.importorskip("distributed")

SCRIPT = Path(__file__).resolve().parent.parent / "scripts" / "hostile_audit.py"

#: Exit statuses of each case's commands, in order (cli.py's table): 0 ok, 2 usage or
#: configuration, 3 kinematics, 6 input file, 7 output, 10 a study with failed cases.
#: Case 4 is 7, 7 (track and study on a full tmpfs) then 0, 0 (the --no-figure pair)
#: when the audit may mount a tmpfs, else only the pair (covered by the named tests).
EXPECTED = {
    1: [0, 0],
    2: [0, 0],
    3: [7],
    5: [0],
    6: [0],
    7: [2],
    8: [3],
    9: [6],
    10: [0, 0],
    11: [2, 2, 2, 2],
    12: [6],
    13: [2, 2],
    14: [6, 6, 6],
    15: [0, 0],
    16: [10],
    17: [0, 2],
    18: [2, 2, 2],
    19: [],
    20: [6, 0, 6],
    21: [0, 6, 6],
}


@pytest.mark.slow
@pytest.mark.timeout(1200)
def test_every_hostile_case_holds():
    r = subprocess.run(
        [sys.executable, str(SCRIPT), "--json"],
        capture_output=True,
        text=True,
        timeout=1200,
        check=False,
    )
    cases = {c["case"]: c for c in map(json.loads, r.stdout.splitlines())}
    assert sorted(cases) == list(range(1, 22)), r.stdout + r.stderr
    for number, want in EXPECTED.items():
        c = cases[number]
        assert c["codes"] == want, c
        assert c["ok"], c
        assert c["wrote"] in (None, False), c
    c4 = cases[4]
    assert c4["ok"] and c4["codes"] in ([7, 7, 0, 0], [0, 0]), c4
    # the bounds of the issue, read from the audit's own measurements
    assert max(cases[11]["seconds"]) < 30
    assert cases[12]["seconds"][0] < 15 and cases[12]["maxrss_mb"][0] < 500
    assert r.returncode == 0, r.stdout + r.stderr
