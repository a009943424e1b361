"""The documentation's facts: the paper's equations as printed and numbered, the code each is said to implement,
an API reference that leaves no public module out, the docstrings' examples, and the citation files.

The equations page (docs/_ext/paper_equations.py) is compared with the paper's LaTeX source where this checkout
has it beside it (``shared/paper`` in a folder above it, or the file named by ``HMFREDUCED_PAPER``): the numbers
are recounted from the source's equation environments, independently of the table, and each transcription must
equal the printed LaTeX up to whitespace.
"""

from __future__ import annotations

import doctest
import importlib
import os
import re
import sys
from pathlib import Path

import pytest
import yaml

import hmfreduced
from hmfreduced import harmonic
from hmfreduced.studies.compare import Row, render

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "docs" / "_ext"))
from paper_equations import EQUATIONS, SECTIONS, display_latex, resolve  # noqa: E402

_BESIDE = [parent / "shared" / "paper" / "energy-exchange-hmf.tex" for parent in ROOT.parents]
PAPER = Path(os.environ.get("HMFREDUCED_PAPER") or next((p for p in _BESIDE if p.is_file()), _BESIDE[0]))
needs_paper = pytest.mark.skipif(not PAPER.is_file(), reason=f"the paper's source is not at {PAPER}")

_ENVIRONMENT = re.compile(r"\\begin\{(equation|eqnarray)\}(.*?)\\end\{\1\}", re.S)
_LABEL = re.compile(r"\\label\{([^}]*)\}")


def _clean(latex: str) -> str:
    return " ".join(_LABEL.sub("", latex).replace(r"\nonumber", "").split())


def printed_equations(tex: str) -> dict:
    """number -> (label or None, LaTeX) of every numbered equation of a revtex source, counted as LaTeX does:
    one number per ``equation``, one per row of an ``eqnarray`` without ``\\nonumber``. An ``eqnarray`` with one
    number is one equation (all its rows); with several, each numbered row is one."""
    body = tex.split(r"\begin{document}", 1)[1]
    out, n = {}, 0
    for m in _ENVIRONMENT.finditer(body):
        env, content = m.groups()
        rows = [content] if env == "equation" else content.split(r"\\")
        numbered = [row for row in rows if r"\nonumber" not in row]
        whole = len(numbered) == 1
        for row in numbered:
            n += 1
            label = _LABEL.search(row)
            out[n] = (label.group(1) if label else None, _clean(content if whole else row))
    return out


# --------------------------------------------------------------------------- the equations page
def test_equation_table_is_complete_and_ordered():
    numbers = [eq.number for eq in EQUATIONS]
    assert numbers == list(range(1, len(EQUATIONS) + 1))
    assert {eq.section for eq in EQUATIONS} <= set(SECTIONS)
    labels = [eq.label for eq in EQUATIONS if eq.label]
    assert len(labels) == len(set(labels))


@needs_paper
def test_equation_numbers_and_latex_are_the_papers():
    printed = printed_equations(PAPER.read_text(encoding="utf-8"))
    assert sorted(printed) == [eq.number for eq in EQUATIONS], "the paper has other numbered equations"
    for eq in EQUATIONS:
        label, latex = printed[eq.number]
        assert label == eq.label, f"Eq. ({eq.number}) is labelled {label!r} in the paper, {eq.label!r} here"
        assert _clean(eq.latex) == latex, f"{eq.title}: the transcription differs from the paper"


def test_brief_numbering_of_the_labels():
    # the labels' printed numbers as the documentation cites them everywhere ("Eq. (38) (w1b)")
    cited = {"Newton": 2, "Z": 3, "mot1": 4, "motn": 5, "rate": 7, "motsingle": 8, "motphi": 9, "motphi-ov": 10,
             "m1a": 13, "mna": 14, "mea": 15, "theta1": 16, "reg1": 17, "m1r1": 18, "mnr1": 19, "reg1a": 20,
             "eta1a": 21, "epsr1a": 22, "reg1b": 23, "anz1": 24, "A1b": 25, "nu1b": 26, "etar1b": 27, "eps1b": 28,
             "A2": 32, "nu2": 33, "r": 34, "w1a1": 35, "w1a": 36, "w1b1": 37, "w1b": 38, "w21": 39, "w2": 40}
    assert {eq.label: eq.number for eq in EQUATIONS if eq.label} == cited


@pytest.mark.parametrize("eq", EQUATIONS, ids=lambda eq: eq.target)
def test_each_equation_names_code_that_exists(eq):
    for dotted in eq.implemented_by:
        resolve(dotted)                                   # raises if the name is stale
    for regime, name in eq.closed_forms:
        assert callable(harmonic.closed_form(regime, name))
    assert eq.implemented_by or eq.note, f"{eq.title} says nothing about the code"


def test_display_latex_keeps_every_row():
    for eq in EQUATIONS:
        shown = display_latex(eq.latex)
        assert shown.count(r"\\") == eq.latex.count(r"\\")
        assert "&=&" not in shown


# --------------------------------------------------------------------------- the API reference
def public_modules() -> list[str]:
    """Every public module of the package, from its files (studies/ is a namespace package)."""
    names = []
    for path in sorted((ROOT / "hmfreduced").rglob("*.py")):
        parts = list(path.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        if parts[-1] != "__main__" and not any(p.startswith("_") for p in parts[1:]):
            names.append(".".join(parts))
    return names


def test_api_reference_lists_every_public_module():
    index = (ROOT / "docs" / "api" / "index.rst").read_text(encoding="utf-8")
    listed = set(re.findall(r"^   (hmfreduced[\w.]*)$", index, re.M))
    missing = sorted(set(public_modules()) - listed)
    assert not missing, f"add to docs/api/index.rst, in its layer: {', '.join(missing)}"
    assert not listed - set(public_modules()), "docs/api/index.rst lists modules that do not exist"


# --------------------------------------------------------------------------- examples in docstrings
def _source(module: str) -> Path:
    base = ROOT / Path(*module.split("."))
    return base / "__init__.py" if base.is_dir() else base.with_suffix(".py")


def _modules_with_examples() -> list[str]:
    return [m for m in public_modules() if ">>>" in _source(m).read_text(encoding="utf-8")]


@pytest.mark.parametrize("name", _modules_with_examples())
def test_docstring_examples_run(name):
    flags = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE
    result = doctest.testmod(importlib.import_module(name), optionflags=flags, verbose=False)
    assert result.attempted > 0
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples of {name} failed (run doctest -v)"


# --------------------------------------------------------------------------- markdown tables
_CELL_BORDER = re.compile(r"(?<!\\)\|")           # a '|' that is not escaped
_RULE = re.compile(r"^\|[-:| ]+\|\s*$")


def malformed_table_rows(text: str) -> list[tuple[int, str]]:
    """(line number, line) of the table rows whose cell count differs from their header's (an unescaped '|'
    inside a cell, such as the quantity "|eps_n| max", shifts every cell after it)."""
    lines, bad, i = text.split("\n"), [], 0
    while i + 1 < len(lines):
        if lines[i].startswith("|") and _RULE.match(lines[i + 1]):
            width, j = len(_CELL_BORDER.split(lines[i].strip())), i + 2
            while j < len(lines) and lines[j].startswith("|"):
                if len(_CELL_BORDER.split(lines[j].strip())) != width:
                    bad.append((j + 1, lines[j]))
                j += 1
            i = j
        else:
            i += 1
    return bad


@pytest.mark.parametrize("name", ["README.md", "docs/findings.md", "docs/validation.md", "docs/architecture.md",
                                  "derivations/REPORT.md", "bench/README.md"])
def test_markdown_tables_are_well_formed(name):
    assert malformed_table_rows((ROOT / name).read_text(encoding="utf-8")) == []


def test_rendered_markdown_escapes_pipes_in_cells():
    row = Row("|eps_n| max", 1.0, None, {"two-body": 2.0}, {"paper": 3.0}, {"two-body": 0.5}, {"paper": 0.5},
              {"paper": 2.0})
    text = render([row], "markdown")
    assert malformed_table_rows(text) == []
    assert r"\|eps_n\| max" in text


# --------------------------------------------------------------------------- how to cite, licence
def test_citation_file():
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text(encoding="utf-8"))
    assert cff["cff-version"] == "1.2.0" and cff["type"] == "software"
    assert cff["version"] == hmfreduced.__version__, "CITATION.cff names another version than the package"
    declared = re.search(r'^license = "([^"]+)"', (ROOT / "pyproject.toml").read_text(encoding="utf-8"), re.M)
    assert cff["license"] == declared.group(1) == "MIT"
    paper = cff["preferred-citation"]
    assert paper["type"] == "article" and paper["journal"] == "Physical Review E"
    assert paper["volume"] == 102 and paper["year"] == 2020
    assert [a["family-names"] for a in paper["authors"]] == ["Sosa", "Zanette"]


def test_licence_is_mit():
    text = (ROOT / "LICENSE").read_text(encoding="utf-8")
    assert text.startswith("MIT License") and "the hmfreduced developers" in text
