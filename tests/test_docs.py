"""docs/ against the code: the documented contract is the one the code produces.

The CSV header, every summary.json key a run writes and every configuration key with its
default are read from the pages and compared with what the package really does, so the
reference cannot drift from the code silently.
"""

from __future__ import annotations

import dataclasses
import re
import sys
from pathlib import Path

import pytest

from rrr_pin.params import Config, RedundancyParams, RobotParams, TrajectoryParams
from rrr_pin.run import CSV_COLUMNS

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

DOCS = Path(__file__).resolve().parent.parent / "docs"
# every page of docs/, found rather than listed, so that a new page is checked too
PAGES = tuple(sorted(path.stem for path in DOCS.glob("*.md")))


def page(name: str) -> str:
    return (DOCS / f"{name}.md").read_text(encoding="utf-8")


def test_pages_exist_and_links_resolve():
    for name in PAGES:
        text = page(name)
        for target in re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", text):
            if "://" in target:
                continue
            assert (DOCS / target).resolve().exists(), f"docs/{name}.md links {target}"


def test_the_index_names_every_page():
    linked = set(re.findall(r"^\| \[[^]]+\]\(([a-z_]+)\.md\)", page("index"), re.M))
    assert {"index", "results", "mechanisms"} <= set(PAGES), PAGES  # the glob found docs/
    assert linked == set(PAGES) - {"index"}, "docs/index.md's table against the pages"


def test_the_readme_names_every_page():
    readme = (DOCS.parent / "README.md").read_text(encoding="utf-8")
    section = readme.split("## Documentation", 1)[1].split("\n## ", 1)[0]
    linked = set(re.findall(r"^- \[docs/([a-z_]+)\.md\]", section, re.M))
    assert linked == set(PAGES), "the README's Documentation list against docs/"


def test_csv_header_is_the_code_s():
    header = re.search(r"^t,x,y,phi,.*$", page("results"), re.M).group(0)
    assert header == ",".join(CSV_COLUMNS)


def _keys(summary: dict, prefix: str = "") -> set:
    out = set()
    for k, v in summary.items():
        out.add(prefix + k)
        if isinstance(v, dict) and k not in (
            "parameters",
            "phase_steps",
            "limit_active",
            "violations",
        ):
            out |= _keys(v, prefix + k + ".")
    return out


def _documented(text: str, dotted: str) -> bool:
    # a key is documented when it appears in backticks, alone or with its parent block
    last = dotted.split(".")[-1]
    return f"`{dotted}`" in text or f"`{last}`" in text


@pytest.mark.parametrize("method", ["qp", "global"])
def test_every_summary_key_is_documented(paper_run, method):
    from rrr_pin.run import run

    if method == "qp":
        summary = paper_run.summary
    else:  # a short path keeps the global method fast; its keys do not depend on length
        short = TrajectoryParams(side=0.08, corner_radius=0.02, speed=0.1, dt=0.01)
        summary = run(
            Config(trajectory=short, redundancy=RedundancyParams(method="global"))
        ).summary
    text = page("results")
    missing = sorted(k for k in _keys(summary) if not _documented(text, k))
    assert not missing, f"summary.json keys not in docs/results.md: {missing}"
    for k in summary["limit_active"]:
        assert f"`{k}`" in text


def _table_rows(text: str) -> dict:
    """``| `key` | default | ...`` rows of the configuration tables: key -> default cell."""
    rows = {}
    for m in re.finditer(r"^\| `(\w+)` \| ([^|]*) \|", text, re.M):
        rows.setdefault(m.group(1), m.group(2).strip())
    return rows


@pytest.mark.parametrize(
    "cls, table",
    [(RobotParams, "robot"), (TrajectoryParams, "trajectory"), (RedundancyParams, "redundancy")],
)
def test_every_configuration_key_is_documented_with_its_default(cls, table):
    rows = _table_rows(page("configuration"))
    for f in dataclasses.fields(cls):
        key = "lambda" if f.name == "lambda_" else f.name
        assert key in rows, f"[{table}] {key} is not in docs/configuration.md"
        default = getattr(cls(), f.name) if f.name not in ("I1", "I2", "Ie") else None
        cell = rows[key].replace("`", "")
        try:
            documented = tomllib.loads(f"v = {cell}")["v"]
        except tomllib.TOMLDecodeError:
            # a formula or a word ("(none)", "m1 l1^2 / 12"): only for derived or empty
            # defaults
            assert default in (None, (), ""), f"[{table}] {key}: default {cell!r} vs {default!r}"
            continue
        if isinstance(default, tuple):
            documented = tuple(tuple(v) if isinstance(v, list) else v for v in documented)
        assert documented == default, f"[{table}] {key}: documented {cell}, code {default!r}"


def test_every_urdf_robot_key_is_documented_with_its_default():
    """``[robot]`` of ``kind = "urdf"``: each key (:data:`rrr_pin.params.URDF_KEYS`) has
    its row in docs/configuration.md; a required one shows no default, an optional one
    :class:`~rrr_pin.robots.urdf.UrdfParams`' default."""
    from rrr_pin.params import URDF_KEYS
    from rrr_pin.robots.urdf import UrdfParams

    rows = _table_rows(page("configuration"))
    defaults = {f.name: f.default for f in dataclasses.fields(UrdfParams)}
    for key, required in URDF_KEYS.items():
        assert key in rows, f"[robot] {key} (kind 'urdf') is not in docs/configuration.md"
        cell = rows[key].replace("`", "")
        if required or key not in defaults:
            assert cell == "(none)", f"[robot] {key}: documented default {cell!r}"
            continue
        documented = tomllib.loads(f"v = {cell}")["v"]
        expected = defaults[key]
        assert (tuple(documented) if isinstance(documented, list) else documented) == (
            expected if expected != () else {}
        ), f"[robot] {key}: documented {cell}, code {expected!r}"


def test_every_mechanism_member_is_in_the_interface_table():
    # docs/mechanisms.md's table of the interface is hand-written: each public member of
    # the Mechanism ABC (methods, properties, class attributes) must have its row there,
    # and each name the table's first column gives must be a member (no stale row)
    from rrr_pin.mechanism import Mechanism

    members = {n for n in dir(Mechanism) if not n.startswith("_")}
    members |= {n for n in Mechanism.__annotations__ if not n.startswith("_")}
    text = (DOCS / "mechanisms.md").read_text(encoding="utf-8")
    table = text[text.index("## What a mechanism is") : text.index("## Planning a mechanism")]
    named = {
        code.split("(")[0]
        for line in table.splitlines()
        if line.startswith("| `")
        for code in re.findall(r"`([^`]+)`", line.split("|")[1])
    }
    assert not members - named, f"members without a row: {sorted(members - named)}"
    assert not named - members, f"rows naming no member: {sorted(named - members)}"


def _module_map_names() -> set[str]:
    """The modules docs/development.md's module map names, as paths under rrr_pin/: a
    row's first column names modules (``a.py``, ``robots/urdf/``; a bare name after the
    first takes its folder: ``redundancy/planner.py``, ``planners.py``), and a folder's
    row names its modules in its text (``robots/urdf/``: ``model.py`` ...)."""
    text = (DOCS / "development.md").read_text(encoding="utf-8")
    table = text[text.index("| Module |", text.index("## Module map")) :]
    table = table[: table.index("\n\n")]
    named: set[str] = set()
    for line in table.splitlines()[2:]:
        cells = line.split("|")
        first, rest = cells[1], "|".join(cells[2:])
        folder = ""
        for code in re.findall(r"`([^`]+)`", first):
            if code.endswith("/"):
                folder = code
                named.add(code + "__init__.py")
                named |= {folder + m for m in re.findall(r"`([a-z_0-9]+\.py)`", rest)}
                # and the modules beside it it names by path (``robots/loop_urdf.py``)
                top = folder.split("/")[0] + "/"
                named |= {
                    m
                    for m in re.findall(r"`((?:[a-z_0-9]+/)+[a-z_0-9]+\.py)`", rest)
                    if m.startswith(top)
                }
            elif "/" in code:
                folder = code.rsplit("/", 1)[0] + "/"
                named.add(code)
            else:
                named.add(folder + code)
    return named


def test_the_module_map_names_every_module():
    # the map in docs/development.md is hand-written: every module of the package must be
    # in it, and every module it names must exist
    package = DOCS.parent / "rrr_pin"
    modules = {p.relative_to(package).as_posix() for p in package.rglob("*.py")}
    named = _module_map_names()
    assert not modules - named, f"modules the map does not name: {sorted(modules - named)}"
    assert not named - modules, f"the map names no such module: {sorted(named - modules)}"
