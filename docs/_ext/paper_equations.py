"""The paper's equations, under their labels and printed numbers, with the code that implements each.

Sosa & Zanette, "Energy exchange in globally coupled mechanical phase oscillators", Phys. Rev. E 102 (2020).
:data:`EQUATIONS` is the one table: the printed number (as the source typesets it), the ``\\label`` (None for the
unlabelled ones), the section, the LaTeX exactly as printed (``tests/test_docs.py`` compares it, whitespace aside,
with the paper's source where that is available, and recounts the numbers from it), a short meaning, the package
objects that implement it and, for a closed form, the ``harmonic.closed_form(regime, name)`` that evaluates the
printed formula. The Sphinx directive ``paper-equations`` renders the table (docs/equations.rst).
"""

from __future__ import annotations

import importlib
import re
from dataclasses import dataclass

from docutils import nodes
from docutils.parsers.rst import Directive
from docutils.statemachine import StringList
from sphinx.util.nodes import nested_parse_with_titles

__all__ = ["Equation", "EQUATIONS", "SECTIONS", "resolve", "display_latex", "rst_lines", "PaperEquations", "setup"]


@dataclass(frozen=True)
class Equation:
    """One printed equation: number, label, section key, LaTeX as printed, meaning, implementers, closed forms."""

    number: int
    label: str | None
    section: str
    latex: str
    meaning: str
    implemented_by: tuple = ()
    closed_forms: tuple = ()        # (regime, name) of hmfreduced.harmonic.closed_form, source "paper"
    note: str = ""

    @property
    def target(self) -> str:
        """The cross-reference target of the equation (``eq-mot1``, ``eq-1`` when unlabelled)."""
        return f"eq-{self.label or self.number}"

    @property
    def title(self) -> str:
        """How the documentation cites it: "Eq. (4) (mot1)"."""
        return f"Eq. ({self.number})" + (f" ({self.label})" if self.label else "")


SECTIONS = {
    "II": "Sect. II: the model",
    "IIA": "Sect. II A: a single oscillator",
    "III": "Sect. III: the reduction to two bodies and deviations",
    "IIIA": "Sect. III A: regime 1a",
    "IIIB": "Sect. III B: regime 1b",
    "IIIC": "Sect. III C: regime 2",
    "IV": "Sect. IV: the rates of energy exchange",
}

_FULL = ("hmfreduced.model.full.rhs", "hmfreduced.model.full.forces", "hmfreduced.model.full.model",
         "hmfreduced.solve.simulate.simulate", "hmfreduced.model.equations.EQUATIONS")
_TWO_BODY = ("hmfreduced.model.reduced.two_body_rhs", "hmfreduced.model.reduced.two_body_jac",
             "hmfreduced.model.reduced.rhs", "hmfreduced.solve.simulate.simulate_reduced",
             "hmfreduced.model.equations.EQUATIONS")
_LINEARISED = ("hmfreduced.model.reduced.linearised_rhs", "hmfreduced.model.reduced.linearised_jac",
               "hmfreduced.model.reduced.rhs", "hmfreduced.model.equations.EQUATIONS")
_CONDITIONS = ("hmfreduced.harmonic.conditions",)
_RATES = ("hmfreduced.harmonic.solve", "hmfreduced.studies.validate.validate")


def _rates(regime: str, who: str) -> tuple:
    return tuple((regime, f"{who}_{kind}") for kind in ("Omega", "Gamma", "F"))


EQUATIONS = (
    # ------------------------------------------------------------------------------------------------ Sect. II
    Equation(1, None, "II", r"{\cal H} = \frac{1}{2}\sum_{n=1}^N p_n^2 -\frac{K}{2N}\sum_{n,m=1}^N \cos (\theta_m-\theta_n) ,",
             "the HMF Hamiltonian, the conservative part of the dynamics",
             ("hmfreduced.model.ledger.energy", "hmfreduced.model.ledger.potential"),
             note="In the rescaled units of Eqs. (4)/(5); the ring-down's energy ledger balances it against the work "
                  "of friction and force."),
    Equation(2, "Newton", "II", r"\ddot \theta_n = \frac{K}{N} \sum_{m=1}^N \sin (\theta_m -\theta_n) -\gamma_n \dot "
             r"\theta_n + F \sin (\omega t-\theta_1) \delta_{n1},",
             "the equations of motion in physical time",
             ("hmfreduced.params.nondimensionalize",),
             note="The package integrates the rescaled form, Eqs. (4)/(5); ``nondimensionalize`` maps physical "
                  "(omega, K, F, gamma_n) to it."),
    Equation(3, "Z", "II", r"R \exp (i \Theta) = \frac{1}{N-1} \sum_{n=2}^N \exp(i\theta_n).",
             "the mean field of the Omega-set (oscillators 2..N)",
             ("hmfreduced.model.full.order_parameter", "hmfreduced.model.kernels.mean_field")),
    Equation(4, "mot1", "II", r"\theta_1'' = \bar K R \sin (\Theta -\theta_1)-\gamma_1 \theta_1' + F \sin ( \tau-\theta_1)",
             "oscillator 1, forced", _FULL),
    Equation(5, "motn", "II", r"\theta_n'' = \bar K R \sin (\Theta -\theta_n)-\gamma_n \theta_n ' + k \sin "
             r"(\theta_1-\theta_n)", "the Omega-set, n = 2..N", _FULL),
    Equation(6, None, "II", r"w_n = \langle \dot \theta_n\ddot \theta_n \rangle_t = \omega^3 \langle \theta_n' "
             r"\theta_n'' \rangle_\tau,", "the mean power received by oscillator n",
             ("hmfreduced.model.kernels.force_terms", "hmfreduced.averaging")),
    Equation(7, "rate", "II", r"w_n = w_n^\Omega + w_n^\Gamma + w_n^F ,",
             "its three parts: from the Omega-set, friction, the force (n = 1) or oscillator 1 (n >= 2)",
             ("hmfreduced.model.kernels.force_terms", "hmfreduced.model.kernels.full_rhs_block",
              "hmfreduced.averaging.window_statistics", "hmfreduced.solve.result.Run"),
             note="Each part is a tapered time average with an error bar (``Run.w_Omega``, ``Run.w_Omega_err`` ...); "
                  "their sum ``Run.balance`` is a diagnostic, never imposed."),
    # ----------------------------------------------------------------------------------------------- Sect. II A
    Equation(8, "motsingle", "IIA", r"\theta ''= -\gamma \theta ' + F \sin (\tau-\theta).",
             "a single forced oscillator", (),
             note="Not integrated on its own: it is the picture behind the regimes' entrainment "
                  "(:func:`hmfreduced.regimes.classify`)."),
    Equation(9, "motphi", "IIA", r"\phi ''= -\gamma \phi ' +\gamma - F \sin \phi \equiv -\gamma \phi '-\frac{dV}{d\phi}.",
             "its phase shift phi = tau - theta: locking (gamma < F) or running", ("hmfreduced.studies.sweep.sweep",),
             note="Its bistability between locking and running is the hysteresis a sweep in F finds at weak coupling."),
    Equation(10, "motphi-ov", "IIA", r"\phi '= 1 - \frac{F}{\gamma} \sin \phi,", "the overdamped limit", (),
             note="Not implemented (the package keeps inertia everywhere)."),
    # ------------------------------------------------------------------------------------------------ Sect. III
    Equation(11, None, "III", r"R \exp (i \Theta) = \exp (i \langle \theta \rangle)",
             "the first reduction hypothesis: R = 1, Theta = <theta>",
             ("hmfreduced.model.reduced.model",),
             note="``form='second-order'`` keeps R = 1 - <eps^2>/2 instead."),
    Equation(12, None, "III", r"\frac{1}{N-1} \sum_{n=2}^N \gamma_n \dot \theta_n = \langle \gamma \rangle \langle "
             r"\dot \theta \rangle ,", "the second: friction decorrelated from the velocities",
             ("hmfreduced.model.reduced.model",),
             note="``form='second-order'`` keeps the correlation C = <(gamma_n - <gamma>) eps_n'>."),
    Equation(13, "m1a", "III", r"\theta_1'' = \bar K \sin (\Theta -\theta_1)-\gamma_1 \theta_1 '+ F \sin (\tau-\theta_1)",
             "the two-body problem: oscillator 1", _TWO_BODY),
    Equation(14, "mna", "III", r"\Theta ''= -\langle \gamma \rangle \Theta '+ k \sin (\theta_1 - \Theta).",
             "the two-body problem: the mean phase of the Omega-set", _TWO_BODY),
    Equation(15, "mea", "III", r"\epsilon_n ''=-\bar K \epsilon_n -\gamma_n \epsilon_n ' -(\gamma_n-\langle \gamma "
             r"\rangle ) \Theta'.", "the deviations eps_n = theta_n - <theta>",
             ("hmfreduced.model.reduced.deviation_rhs", "hmfreduced.model.reduced.rhs",
              "hmfreduced.solve.simulate.simulate_reduced", "hmfreduced.model.equations.EQUATIONS")),
    # ---------------------------------------------------------------------------------------------- Sect. III A
    Equation(16, "theta1", "IIIA", r"\theta_1 (\tau)=\tau - \eta (\tau),", "oscillator 1 entrained, lagging by eta",
             ("hmfreduced.model.reduced.linearised_rhs", "hmfreduced.studies.measure.measure_amplitudes")),
    Equation(17, "reg1", "IIIA", r"F\gg \bar K , \gamma_1.", "the condition of regimes 1a and 1b", _CONDITIONS,
             note="``conditions(p, '1b')`` measures it as the ratios Kbar/F and gamma1/F (<< 1: at most "
                  ":data:`hmfreduced.harmonic.MUCH_LESS`)."),
    Equation(18, "m1r1", "IIIA", r"\eta '' = \bar K \sin (\tau-\Theta )-\gamma_1 ( \eta ' - 1) - F \eta",
             "(m1a) linearised in eta", _LINEARISED),
    Equation(19, "mnr1", "IIIA", r"\Theta ''= -\langle \gamma \rangle \Theta'+ k \sin (\tau- \Theta),",
             "(mna) with theta_1 = tau", _LINEARISED),
    Equation(20, "reg1a", "IIIA", r"\langle \gamma \rangle < k,", "the Omega-set can lock: regime 1a", _CONDITIONS),
    Equation(21, "eta1a", "IIIA", r"\eta =\frac{1}{F} \left[\gamma_1+(N-1) \langle \gamma \rangle \right]=\frac{\Gamma}{F},",
             "oscillator 1's lag in regime 1a", ("hmfreduced.harmonic.regime_1a", "hmfreduced.params.Params.Gamma"),
             (("1a", "eta"),)),
    Equation(22, "epsr1a", "IIIA", r"\epsilon_n = -\frac{1}{K} (\gamma_n-\langle \gamma \rangle),",
             "the locked deviations", ("hmfreduced.harmonic.regime_1a",), (("1a", "eps"),)),
    # ---------------------------------------------------------------------------------------------- Sect. III B
    Equation(23, "reg1b", "IIIB", r"\langle \gamma \rangle \gg k", "the Omega-set precesses slowly: regime 1b",
             _CONDITIONS),
    Equation(24, "anz1", "IIIB", r"\Theta (\tau) = A \cos [(1-\nu) \tau - \Psi]+\nu \tau.",
             "the ansatz of regime 1b", ("hmfreduced.harmonic.regime_1b", "hmfreduced.studies.measure.measure_amplitudes"),
             (("1b", "A"), ("1b", "nu"), ("1b", "Psi"))),
    Equation(25, "A1b", "IIIB", r"A = \frac{k}{\sqrt{1+\langle \gamma \rangle^2}}", "the Omega-set's amplitude",
             ("hmfreduced.harmonic.regime_1b",), (("1b", "A"),)),
    Equation(26, "nu1b", "IIIB", r"\nu = \frac{1}{2}A^2 = \frac{k^2}{2(1+\langle \gamma \rangle^2)}",
             "the precession frequency", ("hmfreduced.harmonic.regime_1b",), (("1b", "nu"),)),
    Equation(27, "etar1b", "IIIB", r"\eta (\tau) = \frac{\gamma_1}{F}+ \frac{\bar K }{\sqrt{\left(F-1 \right)^2 "
             r"+\gamma_1^2 }} \cos (\tau - \psi_1).", "oscillator 1's lag: mean and oscillation",
             ("hmfreduced.harmonic.regime_1b",), (("1b", "eta_mean"), ("1b", "eta_amp"), ("1b", "psi1"))),
    Equation(28, "eps1b", "IIIB", r"\epsilon_n (\tau) = \frac{A (\gamma_n-\langle \gamma \rangle)}{\sqrt{\left(\bar "
             r"K-1 \right)^2+\gamma_n^2}} \cos(\tau-\psi_n).", "the deviations' oscillation",
             ("hmfreduced.harmonic.regime_1b",), (("1b", "eps_amp"),)),
    # ---------------------------------------------------------------------------------------------- Sect. III C
    Equation(29, None, "IIIC", r"F\ll \bar K , \gamma_1,", "the condition of regime 2 (weak forcing)", _CONDITIONS),
    Equation(30, None, "IIIC", r"\begin{array}{rl} \theta_1(\tau) &= a_1 \cos[(1-\nu) \tau-\psi_1]+\nu \tau, \\ "
             r"\Theta(\tau) &= A \cos[(1-\nu) \tau-\Psi]+\nu \tau+\Theta_0. \end{array}", "the ansatz of regime 2",
             ("hmfreduced.harmonic.regime_2", "hmfreduced.studies.measure.measure_amplitudes"),
             (("2", "a1"), ("2", "A"), ("2", "nu"), ("2", "Theta0"))),
    Equation(31, None, "IIIC", r"a_1 &=& \frac{F}{\sqrt{\left[\bar r\bar K-1+ r ( N-1)\right]^2+\left(\bar r \gamma_1 "
             r"+r \Gamma \right)^2}} ,", "oscillator 1's amplitude", ("hmfreduced.harmonic.regime_2",), (("2", "a1"),)),
    Equation(32, "A2", "IIIC", r"A &=& \frac{\sqrt{r}F}{\sqrt{\left[\bar r\bar K-1+ r ( N-1)\right]^2+\left(\bar r "
             r"\gamma_1 +r \Gamma \right)^2}},", "the Omega-set's amplitude", ("hmfreduced.harmonic.regime_2",),
             (("2", "A"),)),
    Equation(33, "nu2", "IIIC", r"\nu= \frac{1}{2} A^2 + \frac{\bar r \gamma_1}{2 \Gamma} a_1^2", "the precession frequency",
             ("hmfreduced.harmonic.regime_2",), (("2", "nu"),)),
    Equation(34, "r", "IIIC", r"r= \frac{ k^2}{(k-1)^2 + \langle \gamma \rangle^2}, \ \ \ \bar r=1-r.",
             "the response ratio of the Omega-set", ("hmfreduced.harmonic.regime_2",), (("2", "r"),)),
    # ------------------------------------------------------------------------------------------------- Sect. IV
    Equation(35, "w1a1", "IV", r"w_1^\Omega &=& -(N-1) \langle \gamma \rangle, \\ w_1^\Gamma &=& -\gamma_1, \\ w_1^F "
             r"&=& (N-1) \langle \gamma \rangle+\gamma_1 .", "regime 1a, oscillator 1", _RATES, _rates("1a", "w1")),
    Equation(36, "w1a", "IV", r"w_n^\Omega &=& \left(1-\frac{1}{N} \right) (\gamma_n-\langle \gamma \rangle), \\ "
             r"w_n^\Gamma &=& -\gamma_n, \\ w_n^F &=& \frac{1}{N} \gamma_n+ \left(1-\frac{1}{N} \right) \langle "
             r"\gamma \rangle,", "regime 1a, the Omega-set (Fig. 2)", _RATES, _rates("1a", "wn")),
    Equation(37, "w1b1", "IV", r"w_1^\Omega &=& -\frac{A^2}{2} (N-1) \langle \gamma \rangle , \\ w_1^\Gamma &=& "
             r"-\gamma_1 , \\ w_1^F &=& \frac{A^2}{2} (N-1) \langle \gamma \rangle+ \gamma_1,",
             "regime 1b, oscillator 1", _RATES, _rates("1b", "w1")),
    Equation(38, "w1b", "IV", r"w_n^\Omega &=& \frac{A^2 (\bar K-1) \bar K}{2} \frac{\gamma_n-\langle \gamma "
             r"\rangle}{(\bar K-1)^2+\gamma_n^2}, \\ w_n^\Gamma &=& -\frac{A^2 }{2}\gamma_n \frac{(\bar K-1)^2+ "
             r"\langle \gamma \rangle^2}{(\bar K-1)^2+\gamma_n^2} , \\ w_n^F &=& \frac{A^2}{2} \frac{(\bar K-1) "
             r"\bar K \langle \gamma \rangle-\gamma_n ( \bar K-1- \langle \gamma \rangle^2 ) }{(\bar "
             r"K-1)^2+\gamma_n^2} ,", "regime 1b, the Omega-set (Fig. 3)", _RATES, _rates("1b", "wn")),
    Equation(39, "w21", "IV", r"w_1^\Omega &=& - (N-1) \langle \gamma \rangle \left( \frac{A^2}{2} + \nu^2 \right), "
             r"\\ w_1^\Gamma &=& -\gamma_1 \left( \frac{a_1^2 }{2} + \nu^2 \right), \\ w_1^F &=& \frac{A^2}{2} "
             r"(N-1) \langle \gamma \rangle+\frac{a_1^2 }{2} \gamma_1 +\Gamma \nu^2 .", "regime 2, oscillator 1",
             _RATES, _rates("2", "w1")),
    Equation(40, "w2", "IV", r"w_n^\Omega &=& \frac{A^2 (\bar K-1) \bar K}{2} \frac{\gamma_n-\langle \gamma "
             r"\rangle}{(\bar K-1)^2+\gamma_n^2} + (\gamma_n-\langle \gamma \rangle) \nu^2, \\ w_n^\Gamma &=& "
             r"-\frac{A^2 }{2}\gamma_n \frac{(\bar K-1)^2+ \langle \gamma \rangle^2}{(\bar K-1)^2+\gamma_n^2}-\gamma_n "
             r"\nu^2 , \\ w_n^F &=& \frac{A^2}{2} \frac{(\bar K-1) \bar K \langle \gamma \rangle-\gamma_n ( \bar "
             r"K-1- \langle \gamma \rangle^2 ) }{(\bar K-1)^2+\gamma_n^2} +\langle \gamma \rangle \nu^2.",
             "regime 2, the Omega-set (Fig. 4)", _RATES, _rates("2", "wn")),
)


def resolve(dotted: str):
    """The object a dotted name of :data:`EQUATIONS` names (module, then attributes); AttributeError if none."""
    parts = dotted.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ModuleNotFoundError:
            continue
        for name in parts[i:]:
            obj = getattr(obj, name)
        return obj
    raise AttributeError(f"{dotted} names nothing importable")


_TRAILING = re.compile(r"\s*[,.]\s*$")


def display_latex(latex: str) -> str:
    """The printed LaTeX as MathJax shows it: eqnarray rows as an aligned block, sentence punctuation dropped."""
    if "&=&" not in latex:
        return _TRAILING.sub("", latex)
    rows = [_TRAILING.sub("", row).replace("&=&", "&=") for row in latex.split(r"\\")]
    return r"\begin{aligned}" + r" \\ ".join(rows) + r"\end{aligned}"


def _status(regime: str, name: str) -> str:
    # the derivation's verdict on the printed formula, written next to the generated code by derivations/
    module = importlib.import_module(f"hmfreduced._generated.regime{regime}")
    return module.STATUS.get(name, "")


def _rst(eq: Equation) -> list[str]:
    title = f"{eq.title}: {eq.meaning}"
    lines = [f".. _{eq.target}:", "", title, "~" * len(title), "", ".. math::", "", "   " + display_latex(eq.latex), ""]
    if eq.implemented_by:
        lines.append("Implemented by " + ", ".join(f":py:obj:`{d.removeprefix('hmfreduced.')} <{d}>`"
                                               for d in eq.implemented_by) + ".")
        lines.append("")
    if eq.closed_forms:
        cells = []
        for regime, name in eq.closed_forms:
            status = _status(regime, name) or "not printed in the paper; the derivation's value"
            cells.append(f'``closed_form("{regime}", "{name}")`` (derivation: {status})')
        lines += ['Closed forms (source ``"paper"``): ' + "; ".join(cells) + ".", ""]
    if eq.note:
        lines += [eq.note, ""]
    return lines


def rst_lines() -> list[str]:
    """The whole table as reStructuredText: one section per paper section, one subsection per equation."""
    lines = []
    for key, heading in SECTIONS.items():
        lines += [heading, "-" * len(heading), ""]
        for eq in EQUATIONS:
            if eq.section == key:
                lines += _rst(eq)
    return lines


class PaperEquations(Directive):
    """``.. paper-equations::`` renders :data:`EQUATIONS` (sections and equations become the page's sections)."""

    has_content = False

    def run(self):
        node = nodes.container()
        nested_parse_with_titles(self.state, StringList(rst_lines(), source="paper_equations.py"), node)
        return node.children


def setup(app):
    """Register the ``paper-equations`` directive."""
    app.add_directive("paper-equations", PaperEquations)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
