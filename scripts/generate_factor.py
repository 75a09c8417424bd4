"""Regenerate the Riccati factorisation kernel ``factor`` of rrr_pin/redundancy/_compiled_factor.py.

The kernel's per-row work (the 9x9 block H = Q_k + F' P_{k+1} F, the 3x3 Cholesky factor
of its accelerations' block, the gains and the next value function) is written out in
scalars: with every entry a local variable, the compiler keeps them in registers, where
loops over small arrays made it reload them around every store (measured on the paper
run's 679 rows: 0.145 against 0.26 ms per factorisation). This script writes that code
between the markers in _compiled_factor.py; tests/test_riccati.py checks that the file
holds what it writes.

It also rewrites the digests of the kernels' modules that other modules' cached kernels
inline (``INLINED_DIGESTS`` of _compiled_ipm.py: :func:`ipm` inlines the kernels of
_compiled_factor.py). numba's cache checks the time stamp of a kernel's own file only, so
a change to a kernel of another file has to change the caller's file too, or the cached
caller would keep the old code; tests/test_compiled.py checks the digests.

    python scripts/generate_factor.py          # rewrite the section and the digests
    python scripts/generate_factor.py --check  # exit 1 if either is out of date
"""

from __future__ import annotations

import argparse
import hashlib
import re
import sys
from pathlib import Path
from typing import Callable, Dict, List, Tuple

KERNELS = Path(__file__).resolve().parent.parent / "rrr_pin" / "redundancy"
TARGET = KERNELS / "_compiled_factor_sizes.py"
#: The slider counts ns that get a factorisation kernel ``factor_<ns>`` (rows of 3 ns
#: variables (s, sd, u), states of 2 ns): the five-bar's 2 and the 3-RRR's 3. Another
#: mechanism's size is added here (and the script run); the structured solver refuses a
#: size without its kernel (rrr_pin.redundancy.riccati.FACTOR_SIZES lists these).
SIZES: Tuple[int, ...] = (2, 3)
#: The kernels' modules whose cached kernels inline kernels of other modules, with those
#: modules (file names in KERNELS), in the order their digests are written (a module's
#: digests block is part of its file, which a later module's digests then see).
INLINING: Dict[str, Tuple[str, ...]] = {
    "_compiled_factor.py": ("_compiled_factor_sizes.py",),
    "_compiled_ipm.py": ("_compiled_factor.py", "_compiled_factor_sizes.py"),
}
DIGESTS = re.compile(r"^INLINED_DIGESTS = \{\n(?:    .*\n)*?\}\n", re.MULTILINE)

PREAMBLE = '''\
"""The Riccati factorisations of the structured interior-point solver, one kernel per
slider count (``factor_<ns>``, ns in scripts/generate_factor.py's SIZES), written by
scripts/generate_factor.py (do not edit: run it);
:func:`rrr_pin.redundancy._compiled_factor.factor` calls the one of its blocks' size.

Each kernel's per-row work (the (3 ns)x(3 ns) block H = Q_k + F' P_{k+1} F, the ns x ns
Cholesky factor of its accelerations' block, the gains and the next value function) is
written out in scalars: with every entry a local variable, the compiler keeps them in
registers, where loops over small arrays made it reload them around every store
(measured on the paper run's 679 rows, ns = 3: 0.145 against 0.26 ms per
factorisation)."""

from __future__ import annotations

import numpy as np

from ._compiled_base import _inner

__all__ = [NAMES]
'''

HEAD = '''\
@_inner
def factor_NS(Q, C, alpha, beta, first, Gn, elim, T3, T2, L, K, M, P, Gam, Psi, Z):
    """Backward Riccati pass over rows first..0 of the matrices, NS sliders
    (:mod:`rrr_pin.redundancy._compiled_factor`): per row the Cholesky factor L of the
    accelerations' block, the gains K (state) and M (parameters), the value function's
    P and Gam, and the parameters' block Psi of row 0 (without the t-t term). The
    dynamics F = [alpha_c I; beta_c I] per column block c of (s, sd, u). Returns -1, or
    the row whose block is not positive definite. (Z: (NW, mp) work array.)"""
    mp = Gn.shape[1]
    P[first + 1] = 0.0
    Gam[first + 1] = Gn
    Psi[:, :] = 0.0
    if elim:
        # the end at rest eliminated: rows n-3 and n-2 are z = T x_{n-3} (see
        # riccati._rest_maps), their value function the substituted stage costs
        n = Q.shape[0]
        for a in range(NX):
            for b in range(NX):
                acc = 0.0
                for i in range(NW):
                    ti3 = T3[i, a]
                    ti2 = T2[i, a]
                    for j in range(NW):
                        acc += ti3 * Q[n - 3, i, j] * T3[j, b] + ti2 * Q[n - 2, i, j] * T2[j, b]
                P[first + 1, a, b] = acc
            for p in range(mp):
                acc = 0.0
                for i in range(NW):
                    acc += T3[i, a] * C[n - 3, i, p] + T2[i, a] * C[n - 2, i, p]
                Gam[first + 1, a, p] = acc
'''


def _two(i: int, j: int) -> str:
    """Two indices in a local's name (the digits run together below 10)."""
    return f"{i}{j}" if max(i, j) < 10 else f"{i}_{j}"


def _p(i: int, j: int) -> str:
    """The local holding P_{k+1}[i, j] (upper triangle)."""
    return "p" + _two(min(i, j), max(i, j))


def _h(u: int, v: int) -> str:
    """The local holding H[u, v] (upper triangle)."""
    return "h" + _two(min(u, v), max(u, v))


def _l(r: int, c: int) -> str:
    """The local holding the Cholesky factor's L[r, c] (r >= c)."""
    return "l" + _two(r, c)


def _inv(r: int) -> str:
    """The local holding 1 / L[r, r]."""
    return "i" + _two(r, r)


def _solve(rhs: List[str], indent: str) -> List[str]:
    """v = Huu^-1 rhs by the Cholesky factor (l, and the inverses i of its diagonal)."""
    ns = len(rhs)
    out = []
    for r in range(ns):
        terms = "".join(f" - {_l(r, c)} * v{c}" for c in range(r))
        value = f"({rhs[r]}{terms})" if terms else rhs[r]
        out.append(f"{indent}v{r} = {value} * {_inv(r)}")
    for r in range(ns - 1, -1, -1):
        terms = "".join(f" - {_l(c, r)} * v{c}" for c in range(r + 1, ns))
        value = f"(v{r}{terms})" if terms else f"v{r}"
        out.append(f"{indent}v{r} = {value} * {_inv(r)}")
    return out


def _parameter_column(
    ns: int, col: str, gam_next: Callable[[int], str], carry: bool, indent: str
) -> List[str]:
    """One parameter's column ``col`` of Z = C_k + F' Gam', M = -Huu^-1 Zu and
    Gam = Zx + Hxu M, reading Gam_{k+1}[i] as ``gam_next(i)``. ``carry``: Gam's column
    also kept in the locals g0.. for the next row (one parameter); else Z's
    accelerations' part stored for Psi."""
    nx, nw = 2 * ns, 3 * ns
    out = []
    for u in range(nw):
        a, i = divmod(u, ns)
        out.append(
            f"{indent}z{u} = C[k, {u}, {col}] + alpha[{a}] * {gam_next(i)} + "
            f"beta[{a}] * {gam_next(ns + i)}"
        )
    if not carry:
        for u in range(nx, nw):
            out.append(f"{indent}Z[{u}, {col}] = z{u}")
    out += _solve([f"z{nx + r}" for r in range(ns)], indent)
    for r in range(ns):
        out.append(f"{indent}M[k, {r}, {col}] = -v{r}")
    for a in range(nx):
        value = f"z{a}" + "".join(f" - {_h(a, nx + r)} * v{r}" for r in range(ns))
        if carry:
            out += [f"{indent}g{a} = {value}", f"{indent}Gam[k, {a}, {col}] = g{a}"]
        else:
            out.append(f"{indent}Gam[k, {a}, {col}] = {value}")
    return out


def generate_size(ns: int) -> str:
    """The kernel ``factor_<ns>``."""
    nx, nw = 2 * ns, 3 * ns
    head = HEAD.replace("NS", str(ns)).replace("NX", str(nx)).replace("NW", str(nw))
    out = [head.rstrip("\n")]
    i4, i8, i12, i16 = " " * 4, " " * 8, " " * 12, " " * 16
    out.append(f"{i4}# products of the dynamics' coefficients, per column blocks (a, b)")
    names = ("alpha", "beta")
    for a in range(3):
        for b in range(3):
            if a <= b:  # (H's blocks (a, b) are needed for a <= b only)
                out.append(f"{i4}aa{a}{b} = {names[0]}[{a}] * {names[0]}[{b}]")
                out.append(f"{i4}bb{a}{b} = {names[1]}[{a}] * {names[1]}[{b}]")
            out.append(f"{i4}ab{a}{b} = {names[0]}[{a}] * {names[1]}[{b}]")
    # one parameter (peak's t; measured on the paper run's peak subproblems: 0.25 ->
    # 0.16 ms per factorisation against the loops over parameters)
    out.append(f"{i4}# one parameter: its Gam column and Psi in locals, carried row to row")
    out.append(f"{i4}psi00 = 0.0")
    for a in range(nx):
        out.append(f"{i4}g{a} = Gam[first + 1, {a}, 0] if mp == 1 else 0.0")
    out.append(f"{i4}for k in range(first, -1, -1):")
    out.append(f"{i8}Pp = P[k + 1]")
    out.append(f"{i8}Gp = Gam[k + 1]")
    out.append(f"{i8}Qk = Q[k]")
    for i in range(nx):
        for j in range(i, nx):
            out.append(f"{i8}{_p(i, j)} = Pp[{i}, {j}]")
    out.append(f"{i8}# H = Q_k + F' P' F (upper triangle)")
    for u in range(nw):
        for v in range(u, nw):
            a, i = divmod(u, ns)
            b, j = divmod(v, ns)
            out.append(
                f"{i8}{_h(u, v)} = Qk[{u}, {v}] + aa{a}{b} * {_p(i, j)} + ab{a}{b} * "
                f"{_p(i, ns + j)} + ab{b}{a} * {_p(ns + i, j)} + bb{a}{b} * {_p(ns + i, ns + j)}"
            )
    out.append(f"{i8}# Cholesky factor of the accelerations' block Huu")
    for c in range(ns):
        if c == 0:
            diag = _h(nx, nx)
        else:
            diag = f"d{c}"
            terms = "".join(f" - {_l(c, m)} * {_l(c, m)}" for m in range(c))
            out.append(f"{i8}d{c} = {_h(nx + c, nx + c)}{terms}")
        out += [f"{i8}if not {diag} > 0.0:", f"{i12}return k"]
        out.append(f"{i8}{_l(c, c)} = np.sqrt({diag})")
        for r in range(c + 1, ns):
            terms = "".join(f" - {_l(r, m)} * {_l(c, m)}" for m in range(c))
            num = f"({_h(nx + c, nx + r)}{terms})" if terms else _h(nx + c, nx + r)
            out.append(f"{i8}{_l(r, c)} = {num} / {_l(c, c)}")
    out.append(f"{i8}Lk = L[k]")
    for r in range(ns):
        for c in range(r + 1):
            out.append(f"{i8}Lk[{r}, {c}] = {_l(r, c)}")
    for r in range(ns):
        out.append(f"{i8}{_inv(r)} = 1.0 / {_l(r, r)}")
    out.append(f"{i8}# K = -Huu^-1 Hux")
    for col in range(nx):
        out += _solve([_h(nx + r, col) for r in range(ns)], i8)
        for r in range(ns):
            out.append(f"{i8}k{_two(r, col)} = -v{r}")
            out.append(f"{i8}K[k, {r}, {col}] = k{_two(r, col)}")
    out.append(f"{i8}# P = Hxx + Hxu K")
    for a in range(nx):
        for b in range(a, nx):
            terms = "".join(f" + {_h(a, nx + r)} * k{_two(r, b)}" for r in range(ns))
            out.append(f"{i8}acc = {_h(a, b)}{terms}")
            out.append(f"{i8}P[k, {a}, {b}] = acc")
            if a != b:
                out.append(f"{i8}P[k, {b}, {a}] = acc")
    out.append(f"{i8}# the parameters: Z = C_k + F' Gam', M = -Huu^-1 Zu, Gam = Zx + Hxu M")
    out.append(f"{i8}if mp == 1:")
    out += _parameter_column(ns, "0", lambda i: f"g{i}", True, i12)
    out.append(f"{i12}psi00 += " + " + ".join(f"z{nx + r} * -v{r}" for r in range(ns)))
    out.append(f"{i12}continue")
    out.append(f"{i8}for q_ in range(mp):")
    out += _parameter_column(ns, "q_", lambda i: f"Gp[{i}, q_]", False, i12)
    psi = " + ".join(f"Z[{nx + r}, q_] * M[k, {r}, r_]" for r in range(ns))
    line = f"{i16}Psi[q_, r_] += {psi}"
    # (as ruff format writes it: on one line where it fits in 100 columns)
    psi_lines = (
        [line] if len(line) <= 100 else [f"{i16}Psi[q_, r_] += (", f"{i16}    {psi}", f"{i16})"]
    )
    out += [
        f"{i8}for q_ in range(mp):",
        f"{i12}for r_ in range(mp):",
        *psi_lines,
        f"{i4}if mp == 1:",
        f"{i8}Psi[0, 0] = psi00",
        f"{i4}return -1",
    ]
    return "\n".join(out) + "\n"


def generate() -> str:
    """The module's text: a kernel ``factor_<ns>`` per size of :data:`SIZES`."""
    names = ", ".join(f'"factor_{ns}"' for ns in SIZES)
    return "\n\n".join([PREAMBLE.replace("NAMES", names)] + [generate_size(n) for n in SIZES])


def current() -> str:
    """The module as it is now (empty where it is missing)."""
    return TARGET.read_text(encoding="utf-8") if TARGET.exists() else ""


def digest(name: str) -> str:
    """SHA-256 of a kernels' module's file (``name`` in KERNELS) [hex]."""
    return hashlib.sha256((KERNELS / name).read_bytes()).hexdigest()


def digests_block(module: str) -> str:
    """The ``INLINED_DIGESTS`` assignment ``module`` should hold (the files it inlines
    from as they are now)."""
    lines = [f'    "{name}": "{digest(name)}",' for name in INLINING[module]]
    return "INLINED_DIGESTS = {\n" + "\n".join(lines) + "\n}\n"


def current_digests(module: str) -> str:
    """The ``INLINED_DIGESTS`` assignment ``module`` holds."""
    found = DIGESTS.search((KERNELS / module).read_text(encoding="utf-8"))
    if found is None:
        raise SystemExit(f"{KERNELS / module}: no INLINED_DIGESTS assignment")
    return found.group(0)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--check", action="store_true", help="only check the section")
    args = parser.parse_args()
    new = generate()
    if args.check:
        if current() != new:
            print(f"{TARGET}: the generated factor kernel is out of date", file=sys.stderr)
            return 1
        for module in INLINING:
            if current_digests(module) != digests_block(module):
                print(f"{KERNELS / module}: INLINED_DIGESTS is out of date", file=sys.stderr)
                return 1
        return 0
    if current() != new:
        TARGET.write_text(new, encoding="utf-8")
        print(f"wrote {TARGET}")
    # (after the section: the digests are of the files as written)
    for module in INLINING:
        old, block = current_digests(module), digests_block(module)
        if old != block:
            path = KERNELS / module
            path.write_text(path.read_text(encoding="utf-8").replace(old, block), encoding="utf-8")
            print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
