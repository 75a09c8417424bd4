"""Regenerate the shipped URDF (models/urdf/rrr_paper.urdf) from the paper's parameters.

With ``--config F`` it writes the URDF of that configuration's robot instead, to ``-o``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from rrr_pin.model import urdf_string
from rrr_pin.params import load_config

DEFAULT_OUT = Path(__file__).resolve().parent.parent / "models" / "urdf" / "rrr_paper.urdf"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--config", help="TOML configuration (robot table used)")
    parser.add_argument("-o", "--output", type=Path, default=DEFAULT_OUT, help="output file")
    args = parser.parse_args()
    robot = load_config(args.config).robot
    args.output.write_text(urdf_string(robot), encoding="utf-8")
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
