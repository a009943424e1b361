"""Jupyter-friendly objects: short reprs, ``_repr_html_``, and progress bars through tqdm.auto.

A repr is one line with the shape, the parameters, the regime and the key rates (never every array: ``repr(State)``
was ~250 lines at N = 100); ``_repr_html_`` is well-formed HTML with the same numbers. Progress: a bar on a terminal,
one in a notebook (tqdm.notebook, whose kernel's stderr is no terminal: the bar is not gated on ``isatty``),
nothing when progress is off or when stderr is a file or a pipe.
"""

from __future__ import annotations

import html.parser
import io
import math
import sys

import pytest
import tqdm.auto
import tqdm.notebook
import tqdm.std

import hmfreduced as h
from hmfreduced._io import progress_bar
from hmfreduced.studies.ringdown import ringdown_run
from hmfreduced.studies.validate import validate

TWO_PI = 2 * math.pi
# a repr longer than this is no one-line summary
MAX_REPR = 260


@pytest.fixture(scope="module")
def run():
    p = h.Params.from_Kbar(100, 0.8, 100.0, h.draw_gamma(100, 0.2, 0.05, seed=1))
    return h.simulate(p, transient=20 * TWO_PI, window=4 * 12 * TWO_PI, n_sub=4, t_eval=[200.0, 201.0])


class _Balanced(html.parser.HTMLParser):
    """Checks that every opened tag is closed in order (void tags aside)."""

    def __init__(self):
        super().__init__()
        self.stack, self.ok = [], True

    def handle_starttag(self, tag, attrs):
        if tag not in ("br", "hr", "img"):
            self.stack.append(tag)

    def handle_endtag(self, tag):
        self.ok &= bool(self.stack) and self.stack.pop() == tag


def _well_formed(text: str) -> bool:
    p = _Balanced()
    p.feed(text)
    p.close()
    return p.ok and not p.stack


def _one_line(r: str) -> None:
    assert "\n" not in r and len(r) <= MAX_REPR and "array(" not in r, r


def test_run_repr_and_html(run):
    r = repr(run)
    _one_line(r)
    assert r.startswith("<Run full model, N=100,") and f"regime {h.classify(run).regime}" in r
    page = run._repr_html_()
    assert _well_formed(page) and f"{run.w_Omega[0]:.8g}" in page and f"{run.w_F[0]:.8g}" in page
    assert page.count("<tr>") == 1 + 1 + 3 + 3          # header, frequency, w_1 and the Omega-set means


def test_state_repr_is_one_line_at_N_100(run):
    st = run.end_state()
    r = repr(st)
    _one_line(r)
    assert "N=100" in r and "200 state values" in r and f"tau={st.t_end:.6g}" in r
    assert _well_formed(st._repr_html_())


def test_validation_repr_and_html():
    p = h.Params.from_Kbar(5, 0.8, 100.0, h.draw_gamma(5, 0.2, 0.05, seed=1))
    v = validate(p, "1b", transient=40 * TWO_PI, window=8 * 12 * TWO_PI)
    r = repr(v)
    _one_line(r)
    assert r.startswith("<Validation custom: validation of regime 1b, N=5") and f"{len(v.rows)} rows" in r
    page = v._repr_html_()
    assert _well_formed(page) and page.count("<tr>") == len(v.rows) + 1


def test_ringdown_repr_and_html(run):
    rd = ringdown_run(run.params, run, duration=10.0)
    r = repr(rd)
    _one_line(r)
    assert "force off at tau=" in r and "ledger residual" in r
    page = rd._repr_html_()
    assert _well_formed(page) and f"{rd.dissipated['osc1'][-1]:.6g}" in page


# --------------------------------------------------------------------------- progress
class _Terminal(io.StringIO):
    def isatty(self):
        return True


def _tiny():
    return h.Params.from_Kbar(3, 0.5, 2.0, h.draw_gamma(3, 0.2, 0.05, seed=1))


def _simulate(progress):
    return h.simulate(_tiny(), transient=0.0, window=24 * TWO_PI, n_sub=2, progress=progress)


@pytest.mark.parametrize("stream, progress, shown", [(_Terminal, True, True), (io.StringIO, True, False),
                                                     (_Terminal, False, False)],
                         ids=["terminal", "file-or-pipe", "off"])
def test_progress_bar_where_it_belongs(stream, progress, shown, monkeypatch):
    err = stream()
    monkeypatch.setattr(sys, "stderr", err)
    _simulate(progress)
    assert ("%|" in err.getvalue()) is shown, err.getvalue()


def test_a_notebook_shows_the_bar(monkeypatch):
    """In a kernel tqdm.auto is (a subclass of) tqdm.notebook, which turns disable=None into False: the kernel's
    stderr is no terminal, and the bar shows all the same (no ipywidgets here: the notebook class below draws text
    where tqdm.notebook draws a widget)."""
    made = []

    class Notebook(tqdm.notebook.tqdm):
        display, close, update = tqdm.std.tqdm.display, tqdm.std.tqdm.close, tqdm.std.tqdm.update
        status_printer = staticmethod(tqdm.std.tqdm.status_printer)

        def __init__(self, *args, **kwargs):
            made.append(kwargs.get("disable", "not given"))
            kwargs["disable"] = bool(kwargs.get("disable", False))       # as tqdm.notebook does
            tqdm.std.tqdm.__init__(self, *args, **kwargs)

    monkeypatch.setattr(tqdm.auto, "tqdm", Notebook)
    kernel = io.StringIO()                   # no terminal, as ipykernel's stream
    monkeypatch.setattr(sys, "stderr", kernel)
    _simulate(True)
    assert made and all(d is None for d in made)
    assert "%|" in kernel.getvalue()


def test_the_one_bar_helper(monkeypatch):
    err = _Terminal()
    monkeypatch.setattr(sys, "stderr", err)
    bar = progress_bar(4, desc="points", unit="point")
    bar.update(4)
    bar.close()
    assert "points" in err.getvalue() and "4/4" in err.getvalue()
    monkeypatch.setattr(sys, "stderr", io.StringIO())
    made = []

    class Counted(tqdm.std.tqdm):
        def __init__(self, *args, **kwargs):
            made.append(kwargs)
            super().__init__(*args, **kwargs)

    monkeypatch.setattr(tqdm.auto, "tqdm", Counted)
    quiet = progress_bar(4, desc="points", unit="point")
    assert quiet.disable and made == []          # no tqdm at all (each makes a semaphore and a thread)
    quiet.update(1)
    quiet.close()
    assert sys.stderr.getvalue() == ""
