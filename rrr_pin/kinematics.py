"""The 3-RRR's kinematics module, now :mod:`rrr_pin.robots.three_rrr.kinematics`.

This name stays importable: it is that very module (``sys.modules`` points here to it),
so every name and every attribute set on it are the same.
"""

import sys

from .robots.three_rrr import kinematics as _module

sys.modules[__name__] = _module
