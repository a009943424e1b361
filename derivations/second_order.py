"""(d) Beyond the paper: the sum rules by construction, and the O(sigma_gamma^2) reduction.

The reduction of Sect. III drops, at O(sigma_gamma^2), the friction-velocity correlation
C = <(gamma_n - <gamma>) eps_n'> from (mna) and (mea), and the deficit R = 1 - <eps^2>/2 of the order
parameter. Both matter: without C the deviations of (mea) do not keep sum_n eps_n = 0 (the mean of
(mea) over the Omega-set is forced by -C), so the rates built on them break the exact sum rules
sum_n w_n^Omega = 0 and w_1^Omega + sum_n w_n^F = 0 at O(sigma^2); and C changes the friction that the
Omega-set's mean phase feels, which is the few-per-cent error of oscillator 1's rates.

Steps (one function each, recorded on the :class:`~derivations.core.Derivation`):

1. :func:`second_order_equations` -- (mot1)/(motn) averaged and subtracted to O(delta^2) (delta ~ sigma):
   Theta'' = -<gamma> Theta' - C + k R sin(theta_1 - Theta); theta_1'' = Kbar R sin(Theta - theta_1) - ...;
   eps_n'' = -Kbar eps_n - gamma_n eps_n' - g_n Theta' + C - k cos(theta_1 - Theta) eps_n
   - (k/2) sin(theta_1 - Theta)(eps_n^2 - <eps^2>), R = 1 - <eps^2>/2. This is ``form="second-order"``
   of :mod:`hmfreduced.reduced`.
2. :func:`mean_of_deviations` -- the Omega-set mean of that deviation equation is homogeneous in <eps>:
   sum_n eps_n = 0 is kept exactly; C is the force that keeps it (the definition of Theta).
3. :func:`correlation_closure` -- at the first harmonic (frequency 1 - nu -> 1) each deviation answers
   the forcing -g_n Theta' + C with the response chi_n = 1/(Kd - 1 + i gamma_n). Solving <eps_n> = 0 for C
   (two real components) gives C = (gamma_R - <gamma>) Theta' - gamma_I Theta (oscillating parts), with
   the *effective damping* gamma_R + i gamma_I = <chi gamma>/<chi>; in moments M_0 = <1/D_n>,
   M_1 = <gamma_n/D_n>, D_n = (Kd - 1)^2 + gamma_n^2: gamma_R = M_1/W, gamma_I = (Kd - 1)(1 - M_0/W),
   W = (Kd - 1)^2 M_0^2 + M_1^2. No expansion in sigma: it sums the linear deviation problem exactly.
   The deviations are then eps_n = -chi_n (gamma_n - gamma_R - i gamma_I) (i Theta) at the first harmonic.
4. :func:`sigma_expansion` -- the moments for a damping distribution of mean <gamma> and variance
   sigma^2: gamma_R + i gamma_I = <gamma> - i sigma^2 chi(<gamma>) + O(sigma^3).
5. Regime 1b (:func:`regime_1b`) and regime 2 (:func:`regime_2`): the harmonic balance of the paper's
   ansatz with C in the equation of Theta (the "second-order" source; in 1b its mean also keeps the
   oscillation of eta that (mnr1) drops, -k eta cos(tau - Theta): its dissipative part gamma_1 Kbar/F^2
   shifts nu by ~1% in Figs. 3), and with the consistent
   deviations only (the "consistent" source: Theta as in the first-order derivation, the deviations
   fixed by sum_n eps_n = 0). R - 1 = O(sigma^2 A^2) in 1b and 2 enters at relative O(A^2), beyond
   the harmonic balance's order: it is dropped there (kept in the numerical second-order model).
6. The rates: the averages of :mod:`derivations.rates` (as for "derived") with these solutions.
   Oscillator 1's w_1^Omega follows from the exact identity w_1^Omega = -sum_{n>=2} gamma_n <theta_n'^2>
   (:func:`energy_rates`), so all four exact identities hold by construction.

Regime 1a: in the locked state eps_n is constant, C = 0 identically and the static response 1/Kd is
the same for every oscillator, so the derived forms already keep sum_n eps_n = 0 (no new forms).
"""

from __future__ import annotations

import sympy as sp

from . import harmonic_balance as hb
from . import paper, regime1b, regime2
from .core import Derivation, Phase, compare, harmonics, order_part, scale, simplify_rational, truncate
from .harmonic_balance import Ec, Es, P, Q, e0
from .reduction import C, m2
from .reduction import e0 as r_e0
from .reduction import e1 as r_e1
from .reduction import g as r_g
from .symbols import A, F, Kbar, Kd, N, Theta0, epsilon, gamma_mean, gamma_n, k, nu, sigma, x

p1, q1, Fc, Fs, chi_ph = regime2.p1, regime2.q1, regime2.Fc, regime2.Fs, regime2.chi

# the effective (complex) damping of the Omega-set's mean phase and the Omega-set moments that give it
gamma_R = sp.Symbol("gamma_R", positive=True)
gamma_I = sp.Symbol("gamma_I", real=True)
M0 = sp.Symbol("M_0", positive=True)
M1 = sp.Symbol("M_1", positive=True)
Cc, Cs = sp.symbols("C_c C_s", real=True)
Ebar = sp.Symbol("Ebar", real=True)  # <eps> over the Omega-set
Ebar1, Ebar2 = sp.symbols("Ebar' Ebar''", real=True)


class OmegaMean(sp.Function):
    """<f(gamma_n)> over the Omega-set (printed as numpy.mean over the array gamma_n)."""

    nargs = 1

    def _latex(self, printer):
        return rf"\left\langle {printer._print(self.args[0])} \right\rangle_\Omega"


def D_n(Kd_):
    return (Kd_ - 1) ** 2 + gamma_n**2


def effective_damping(Kd_) -> dict:
    """gamma_R, gamma_I as functions of the moments, and the moments as Omega-set means."""
    a = Kd_ - 1
    W = a**2 * M0**2 + M1**2
    return {gamma_R: M1 / W, gamma_I: a * (1 - M0 / W),
            M0: OmegaMean(1 / D_n(Kd_)), M1: OmegaMean(gamma_n / D_n(Kd_))}


# --------------------------------------------------------------------------- 1. the equations
def second_order_equations(D: Derivation, red: Derivation) -> None:
    from .core import sin_shift
    from .reduction import Theta, d, theta1
    Th = red.product("Theta_dd")  # Omega-set average of (motn) to delta^2 (reduction, step 5)
    R2 = 1 - m2 / 2
    th1 = Kbar * R2 * sp.sin(Theta - theta1)
    gn = gamma_mean + r_g
    x_ = theta1 - Theta
    dev = (-Kbar * r_e0 - gn * r_e1 - r_g * d(Theta) + C - k * sp.cos(x_) * r_e0
           - k * sp.sin(x_) * (r_e0**2 - m2) / 2)
    # check: (motn) - (Omega-average), with theta_n = Theta + eps_n and R = 1 (the Kbar self-coupling of the
    # deviation is linear at this order), expanded to second order in eps_n
    rhs_n = -Kbar * r_e0 - gn * (d(Theta) + r_e1) + k * sin_shift(x_, -r_e0, 2)
    mean_rhs = -gamma_mean * d(Theta) - C + k * sp.sin(x_) * R2
    if sp.expand(sp.expand_trig(rhs_n - mean_rhs - dev)) != 0:
        raise AssertionError("the second-order deviation equation is not (motn) minus its average")
    D.step("second-order equations", "keep the O(sigma^2) terms the reduction drops: the correlation C, the deficit "
           "R = 1 - <eps^2>/2 (in the coupling of oscillator 1 and, as <cos eps_n>, in that of the Omega-set to "
           "oscillator 1), and the k-coupling of the deviations to second order in eps_n; dropped: O(sigma^3) "
           "(<eps^3>, the cubic part of Kbar R sin(Theta - theta_n))",
           Theta_dd=sp.collect(sp.expand(Th.subs(sp.Symbol("delta", positive=True), 1)), [C, m2]),
           theta1_dd_coupling=th1, eps_dd=dev)
    D.results["eps_dd"] = dev


def mean_of_deviations(D: Derivation) -> None:
    """<eps_n> obeys a homogeneous equation: the sum rule sum_n eps_n = 0 is kept."""
    dev = sp.expand(D.results["eps_dd"])
    out = []
    for t in sp.Add.make_args(dev):
        p = t.as_powers_dict()
        ng, n0, n1 = int(p.get(r_g, 0)), int(p.get(r_e0, 0)), int(p.get(r_e1, 0))
        c = t / (r_g**ng * r_e0**n0 * r_e1**n1)
        if (ng, n0, n1) == (0, 0, 0):
            out.append(c)
        elif (ng, n0, n1) == (1, 0, 1):
            out.append(c * C)
        elif (ng, n0, n1) == (0, 2, 0):
            out.append(c * m2)
        elif (ng, n0, n1) == (0, 1, 0):
            out.append(c * Ebar)
        elif (ng, n0, n1) == (0, 0, 1):
            out.append(c * Ebar1)
        elif ng == 1 and n0 == n1 == 0:
            continue  # <g> = 0
        else:
            raise AssertionError(f"unexpected term {t}")
    avg = sp.expand(sp.Add(*out))
    homogeneous = sp.expand(avg.subs({Ebar: 0, Ebar1: 0}))
    if homogeneous != 0:
        raise AssertionError(f"the mean deviation is forced: {homogeneous}")
    D.step("mean of the deviations", "average the deviation equation over the Omega-set (<g> = 0, C = <g eps'>, "
           "<eps^2> = m_2): what remains is linear and homogeneous in <eps>, so <eps> = 0 is kept for all times; "
           "(mea) without C gives <eps>'' = ... - C instead", Ebar_dd=avg)


# --------------------------------------------------------------------- 3. the correlation closure
def _omega_mean_rational(expr, Kd_):
    """<expr> over the Omega-set for expr = poly(gamma_n)/D_n + poly(gamma_n), in the moments M_0, M_1.

    gamma_n^2/D_n = 1 - (Kd - 1)^2/D_n reduces every power; plain powers of gamma_n need <gamma> only
    up to the first (an error is raised otherwise).
    """
    e = sp.cancel(sp.together(expr))
    num, den = sp.fraction(e)
    den_poly = sp.Poly(den, gamma_n)
    target = sp.Poly(D_n(Kd_), gamma_n)
    q, rmd = sp.div(den_poly, target)
    if rmd.is_zero and q.degree() == 0:
        c = q.as_expr()
        pq, pr = sp.div(sp.Poly(num, gamma_n), target)
        poly_part = pq.as_expr() / c
        rest = sp.Poly(pr.as_expr() / c, gamma_n)
        mean = sp.Integer(0)
        for (j,), coef in rest.terms():
            mean += coef * {0: M0, 1: M1}[j]
        pp = sp.Poly(poly_part, gamma_n)
    elif den_poly.degree() == 0:
        mean = sp.Integer(0)
        pp = sp.Poly(num / den, gamma_n)
    else:
        raise ValueError(f"not of the form poly/D_n: {expr}")
    for (j,), coef in pp.terms():
        if j > 1:
            raise ValueError("second moment of gamma_n needed")
        mean += coef * gamma_mean**j
    return sp.expand(mean)


def consistent_deviation(Kd_, theta_osc, weights: dict) -> dict:
    """eps_n = E_c cos x + E_s sin x answering -(gamma_n - gamma_R) Theta' - gamma_I Theta at frequency 1."""
    dev = Ec * sp.cos(x) + Es * sp.sin(x)
    Th_d = sp.diff(theta_osc, x)
    forcing = -(gamma_n - gamma_R) * Th_d - gamma_I * theta_osc
    res = sp.diff(dev, x, 2) + gamma_n * sp.diff(dev, x) + Kd_ * dev - forcing
    h = harmonics(res)
    s = sp.solve([h[("cos", 1)], h[("sin", 1)]], [Ec, Es], dict=True)[0]
    return {key: simplify_rational(v) for key, v in s.items()}


def correlation_closure(D: Derivation) -> None:
    """Solve <eps_n> = 0 for the first harmonic of C; identify the effective damping."""
    Kd_ = Kd
    dev = Ec * sp.cos(x) + Es * sp.sin(x)
    Th = P * sp.cos(x) + Q * sp.sin(x)
    Cx = Cc * sp.cos(x) + Cs * sp.sin(x)
    res = sp.diff(dev, x, 2) + gamma_n * sp.diff(dev, x) + Kd_ * dev + (gamma_n - gamma_mean) * sp.diff(Th, x) - Cx
    h = harmonics(res)
    s = sp.solve([h[("cos", 1)], h[("sin", 1)]], [Ec, Es], dict=True)[0]
    means = [_omega_mean_rational(s[Ec], Kd_), _omega_mean_rational(s[Es], Kd_)]
    cs = sp.solve(means, [Cc, Cs], dict=True)[0]
    cs = {kk: simplify_rational(v) for kk, v in cs.items()}
    # identify: C = (gamma_R - <gamma>) Theta' - gamma_I Theta at the first harmonic
    eff = effective_damping(Kd_)
    C_eff = (eff[gamma_R] - gamma_mean) * sp.diff(Th, x) - eff[gamma_I] * Th
    hC = harmonics(C_eff)
    for key, comp in ((("cos", 1), Cc), (("sin", 1), Cs)):
        if simplify_rational(hC[key] - cs[comp]) != 0:
            raise AssertionError("the closure is not the effective damping <chi gamma>/<chi>")
    # the definition C = <g eps'> holds with the same solution (the two are equivalent)
    s_c = {kk: v.subs(cs) for kk, v in s.items()}
    Cdef = [_omega_mean_rational(sp.expand((gamma_n - gamma_mean) * sp.diff(Ec * sp.cos(x) + Es * sp.sin(x), x)
                                          .subs(s_c)).coeff(f), Kd_) for f in (sp.cos(x), sp.sin(x))]
    # rewrite with M_2 = <gamma^2/D> eliminated: checked numerically-exactly by cancel
    if any(simplify_rational(c - cs[comp]) != 0 for c, comp in zip(Cdef, (Cc, Cs))):
        raise AssertionError("C = <(gamma_n - <gamma>) eps_n'> does not follow from <eps_n> = 0")
    D.step("correlation closure", "first harmonic (frequency 1 - nu -> 1): eps_n answers -g_n Theta' + C with "
           "chi_n = 1/(Kd - 1 + i gamma_n); <eps_n> = 0, two linear equations for C_c, C_s (checked: then also "
           "C = <g_n eps_n'>). Result: C = (gamma_R - <gamma>) Theta' - gamma_I Theta, with gamma_R + i gamma_I = "
           "<chi gamma>/<chi>", C_c=cs[Cc], C_s=cs[Cs], gamma_R=eff[gamma_R], gamma_I=eff[gamma_I],
           M_0=eff[M0], M_1=eff[M1])
    dv = consistent_deviation(Kd_, Th, {})
    D.step("consistent deviations", "eps_n = -chi_n (gamma_n - gamma_R - i gamma_I) (i Theta): the forcing of each "
           "deviation is -(gamma_n - gamma_R) Theta' - gamma_I Theta; their Omega-set mean vanishes identically",
           E_c=dv[Ec], E_s=dv[Es])
    D.results.update({"closure": cs, "dev_consistent": dv})


def sigma_expansion(D: Derivation) -> None:
    """gamma_R, gamma_I to O(sigma^2) for a damping distribution of mean <gamma> and variance sigma^2."""
    a = Kd - 1
    f0, f1 = 1 / D_n(Kd), gamma_n / D_n(Kd)
    mom = {}
    for sym, f in ((M0, f0), (M1, f1)):
        mom[sym] = f.subs(gamma_n, gamma_mean) + sigma**2 / 2 * sp.diff(f, gamma_n, 2).subs(gamma_n, gamma_mean)
    W = a**2 * M0**2 + M1**2
    out = {}
    for name, expr in (("gamma_R", M1 / W), ("gamma_I", a * (1 - M0 / W))):
        ser = sp.series(expr.subs(mom), sigma, 0, 3).removeO()
        out[name] = sp.factor(simplify_rational(ser.coeff(sigma, 2)))
        if simplify_rational(ser.coeff(sigma, 0) - (gamma_mean if name == "gamma_R" else 0)) != 0:
            raise AssertionError("the effective damping must reduce to <gamma> at sigma = 0")
    chi0 = 1 / (a + sp.I * gamma_mean)
    expected = sp.expand_complex(-sp.I * chi0)
    if (simplify_rational(out["gamma_R"] - sp.re(expected)) != 0
            or simplify_rational(out["gamma_I"] - sp.im(expected)) != 0):
        raise AssertionError("gamma_R + i gamma_I = <gamma> - i sigma^2 chi(<gamma>) + O(sigma^3)")
    D.step("sigma expansion", "M_j = f_j(<gamma>) + sigma^2 f_j''(<gamma>)/2 + O(third moment): "
           "gamma_R + i gamma_I = <gamma> - i sigma^2 / (Kd - 1 + i <gamma>) + O(sigma^3)",
           gamma_R_sigma2=out["gamma_R"], gamma_I_sigma2=out["gamma_I"])
    D.comparisons.append(compare(
        "Sect. III: friction decorrelation", "effective damping gamma_R", gamma_mean + sigma**2 * out["gamma_R"],
        gamma_mean, hypotheses="first harmonic of the linear deviations, C kept (closure)",
        order="the paper's <gamma> is the sigma^0 term", scaling={sigma: sigma * epsilon}, kept=1,
        variant="second-order", base=False, param_meaning="sigma_gamma",
        size="-sigma^2 Re(i chi(<gamma>)): the friction the Omega-set's mean phase feels at the forcing frequency",
        display=sigma**2 * out["gamma_R"]))
    D.results["gamma_sigma2"] = out


# ------------------------------------------------------------------------------------ regime 1b
def _hb_theta_1b(D: Derivation, mnr1, with_C: bool) -> dict:
    """(mnr1) [+ C] with the ansatz (anz1): P, Q at order epsilon, nu at epsilon^2 (cf. regime1b).

    C and eta's oscillation are added to the residual in the ansatz's terms: C acts on the oscillating part
    of Theta at the first harmonic (frequency 1 - nu -> 1), which is not a function of Theta(tau)."""
    W = regime1b.WEIGHTS
    Th = Phase(0, 1, P * sp.cos(x) + Q * sp.sin(x))
    res = hb.residual(Th, mnr1, {paper.Theta: Th}, nu, W, 2)
    if with_C:
        osc = scale(Th.osc, W)
        extra = (gamma_R - gamma_mean) * sp.diff(osc, x) - gamma_I * osc
        # the oscillation of eta that (mnr1) drops: -k sin(tau - eta - Theta) = -k sin(x - Theta~) + k eta~ cos x;
        # it feeds only the mean (nu), where its dissipative part gamma_1 Kbar/F^2 is comparable to A's
        extra += k * epsilon * (epsilon * regime1b.U * sp.cos(x) + epsilon * regime1b.V * sp.sin(x)) * sp.cos(x)
        res = truncate(res + extra, {epsilon: 2})
    h = harmonics(res)
    sol = sp.solve([order_part(h[("cos", 1)], epsilon, 1), order_part(h[("sin", 1)], epsilon, 1)], [P, Q],
                   dict=True)[0]
    nu_sol = sp.solve(order_part(h[0], epsilon, 2).subs(sol), nu)[0]
    out = {P: simplify_rational(sol[P]), Q: simplify_rational(sol[Q]), nu: simplify_rational(nu_sol)}
    A2 = simplify_rational(out[P] ** 2 + out[Q] ** 2)
    D.step(f"regime 1b: harmonic balance of (mnr1){' + C' if with_C else ''}",
           "as regime1b, with C = (gamma_R - <gamma>) Theta' - gamma_I Theta in the equation of Theta, and the "
           "oscillation U cos x + V sin x of eta in its mean (the -k eta cos(tau - Theta) that (mnr1) drops)" if with_C
           else "(mnr1) as in regime1b (first-order Theta)", P=out[P], Q=out[Q], A2=A2, nu=out[nu],
           nu_over_A2=simplify_rational(out[nu] / A2))
    out["A2"] = A2
    return out


def _deviation_mean_1b(mea_k, dev: dict, sol: dict) -> sp.Expr:
    """Constant part of eps_n at O(A^2): -g_n nu/Kbar - (k/(2 Kbar)) E_c (the parametric k-coupling).

    From the deviation equation with the k-coupling kept (``mea_k``), theta_1 = tau in it as in regime1b."""
    Th = Phase(0, 1, P * sp.cos(x) + Q * sp.sin(x))
    devp = Phase(0, 0, e0 + Ec * sp.cos(x) + Es * sp.sin(x))
    functions = {paper.Theta: Th, paper.eps_n: devp, paper.theta1: hb.DRIVE}
    res = hb.residual(devp, mea_k, functions, nu, regime1b.WEIGHTS, 2)
    h = harmonics(res, nmax=0)
    mean = sp.solve(order_part(h[0], epsilon, 2), e0)[0]
    return simplify_rational(mean.subs(dev).subs(sol))


def as_squares(poly: sp.Expr) -> sp.Expr | None:
    """A polynomial that is a sum of squares, written as one (a (x + b/(2a))^2 + ..., completing the square in
    one variable after another), or None.

    Expanded, such a polynomial can round below zero where it vanishes: (gamma_n - gamma_R)^2 + gamma_I^2 is
    ~1e-34 at a uniform damping, its expanded form -2 gamma_R gamma_n + gamma_n^2 + gamma_R^2 + gamma_I^2 rounds
    to -1e-17 there, and the square root of the amplitude gives nan; written as squares, every term is >= 0 in
    floating point too."""
    e = sp.expand(poly)
    if e.is_number:
        return e if e >= 0 else None
    for v in sorted(e.free_symbols, key=lambda s: s.name):
        P = sp.Poly(e, v)
        if P.degree() != 2:
            continue
        a, b, c = P.all_coeffs()
        if not (a.is_number and a > 0):
            continue
        rest = sp.expand(c - b**2 / (4 * a))
        tail = sp.S.Zero if rest == 0 else as_squares(rest)
        if tail is not None:
            return a * (v + sp.factor(b / (2 * a))) ** 2 + tail
    return None


def _amplitude(dev: dict) -> sp.Expr:
    """|amplitude| sqrt(Ec^2 + Es^2) of the first harmonic of eps_n, the polynomial factors of the radicand that
    are sums of squares written as such (:func:`as_squares`)."""
    num, den = sp.fraction(sp.factor(sp.cancel(dev[Ec] ** 2 + dev[Es] ** 2)))

    def squares(side):
        out = []
        for f in sp.Mul.make_args(side):
            base, exp = f.as_base_exp()
            sq = as_squares(base) if base.is_polynomial() and not base.is_number else None
            out.append(f if sq is None else sq**exp)
        return sp.Mul(*out, evaluate=False) if len(out) > 1 else out[0]

    return sp.sqrt(squares(num) / squares(den))


def regime_1b(D: Derivation, d1b: Derivation, mnr1, mea_k) -> None:
    raw = d1b.results["rates_raw"]
    uv = {regime1b.U: d1b.results["U"], regime1b.V: d1b.results["V"]}
    w1G_mu2 = d1b.results["w1_Gamma_mu2"].subs(uv)
    first = _hb_theta_1b(D, mnr1, with_C=False)
    second = _hb_theta_1b(D, mnr1, with_C=True)
    second[nu] = simplify_rational(second[nu].subs(uv))
    eff = effective_damping(Kbar)
    for variant, sol in (("consistent", first), ("second-order", second)):
        s_th = {P: sol[P], Q: sol[Q], nu: sol[nu]}
        dv = consistent_deviation(Kbar, P * sp.cos(x) + Q * sp.sin(x), {})
        dv = {kk: simplify_rational(v.subs(s_th)) for kk, v in dv.items()}
        dv[e0] = _deviation_mean_1b(mea_k, dv, s_th)
        eta_mean = simplify_rational(d1b.results["eta_mean_PQ"].subs(s_th))
        s = {**s_th, regime1b.eta0: eta_mean, **uv, **dv}
        rates = {}
        for name, tot in raw.items():
            order2 = truncate(tot.xreplace({nu: nu * epsilon**2, e0: e0 * epsilon**2, P: P * epsilon,
                                            Q: Q * epsilon, Ec: Ec * epsilon, Es: Es * epsilon, k: k * epsilon}),
                              {epsilon: 2}).subs(epsilon, 1)
            rates[name] = simplify_rational(order2.subs(s).subs(Kd, Kbar))
        rates["w1_Gamma"] = simplify_rational(rates["w1_Gamma"] + w1G_mu2)
        rates, note = energy_rates(rates, sol, dv, variant, regime="1b")
        D.step(f"regime 1b: {variant} rates", note, **{f"{n}": v for n, v in rates.items()}, eta_mean=eta_mean,
               eps_mean=dv[e0])
        D.results[f"1b_{variant}"] = {"sol": sol, "dev": dv, "eta_mean": eta_mean, "rates": rates,
                                      "eps_amp": _amplitude(dv)}
    # compare the new amplitude with the first-order one (A1b): the difference is O(sigma^2)
    A2_sig = second["A2"].subs({gamma_R: gamma_mean + sigma**2 * D.results["gamma_sigma2"]["gamma_R"].subs(Kd, Kbar),
                                gamma_I: sigma**2 * D.results["gamma_sigma2"]["gamma_I"].subs(Kd, Kbar)})
    D.comparisons.append(compare("A1b", "A^2", A2_sig, first["A2"], hypotheses="(mnr1) + C, (anz1); closure to "
                                 "O(sigma^2)", order="(A1b) is the sigma^0 term", scaling={sigma: sigma * epsilon},
                                 kept=1, variant="second-order", base=False, param_meaning="sigma_gamma",
                                 size="O(sigma^2): the effective damping replaces <gamma>"))
    D.results["eff_1b"] = eff


def energy_rates(rates: dict, sol: dict, dev: dict, variant: str, regime: str) -> tuple[dict, str]:
    """Close the ledger: w_n^F from the per-oscillator balance, and (second-order) w_1^Omega from the identity.

    The direct averages of the power terms at the truncation order balance only to that order once the
    consistent deviations are used; the exact stationary balance w_n^Omega + w_n^Gamma + w_n^F = 0 fixes
    w_n^F. With C in the equation of Theta (second-order) the exact identity w_1^Omega = -sum_n gamma_n
    <theta_n'^2> = (N-1) <w_n^Gamma> fixes w_1^Omega, and the balance of oscillator 1 w_1^F.
    """
    out = dict(rates)
    out["wn_F_direct"] = rates["wn_F"]
    out["wn_F"] = simplify_rational(-(rates["wn_Omega"] + rates["wn_Gamma"]))
    note = "w_n^F from the exact per-oscillator balance (the direct average is kept as wn_F_direct)"
    if variant == "second-order":
        out["w1_Omega_direct"] = rates["w1_Omega"]
        out["w1_Omega"] = (N - 1) * OmegaMean(rates["wn_Gamma"])
        note += "; w_1^Omega = (N-1) <w_n^Gamma> (exact identity)"
    out["w1_F"] = -(out["w1_Omega"] + rates["w1_Gamma"])
    out["w1_F"] = out["w1_F"] if out["w1_F"].has(OmegaMean) else simplify_rational(out["w1_F"])
    note += "; w_1^F from the exact balance of oscillator 1"
    return out, note


# ------------------------------------------------------------------------------------- regime 2
def _hb_2(D: Derivation, eqs: dict, with_C: bool) -> dict:
    """(m1a), (mna) [+ C] with Theta = nu tau + Theta_0 + A cos x (time origin Psi = 0): amplitude form.

    ``eqs``: (m1a), (mna) from the reduction; C is added to the residual of (mna) in the ansatz's terms."""
    w = {**regime2.WEIGHTS, A: epsilon}
    th1 = Phase(0, 1, p1 * sp.cos(x) + q1 * sp.sin(x))
    Th = Phase(0, 1, Theta0 + A * sp.cos(x))
    drive = Phase(1, 1, chi_ph)
    functions = {paper.theta1: th1, paper.Theta: Th}
    res1 = hb.residual(th1, eqs["m1a"], functions, nu, w, 2, drive=drive)
    res2 = hb.residual(Th, eqs["mna"], functions, nu, w, 2, drive=drive)
    if with_C:
        osc = scale(A * sp.cos(x), w)
        res2 = truncate(res2 + (gamma_R - gamma_mean) * sp.diff(osc, x) - gamma_I * osc, {epsilon: 2})
    s, ms, F2, a12 = regime2.solve_amplitude_form(res1, res2, chi_ph)
    A2_of_F = simplify_rational(A**2 * F**2 / F2)  # the problem is linear at order epsilon: F^2 proportional to A^2
    D.step(f"regime 2: harmonic balance of (m1a), (mna){' + C' if with_C else ''}",
           "as regime2's amplitude parametrisation" + (", with C = (gamma_R - <gamma>) Theta' - gamma_I Theta in "
                                                       "the equation of Theta" if with_C else ""),
           F_sq=F2, a1_sq=a12, nu=ms[nu], Theta0=ms[Theta0], A_sq_of_F=A2_of_F)
    return {**s, **ms, "F_sq": F2, "a1_sq": a12, "A_sq_of_F": A2_of_F}


def _deviation_2(mea_k, sol: dict) -> dict:
    """Consistent deviations in regime 2 (stiffness Kbar + k), the constant part from ``mea_k`` (the deviation
    equation with the k-coupling kept)."""
    Kk = Kbar + k
    dv = consistent_deviation(Kk, A * sp.cos(x), {})
    w = {**regime2.WEIGHTS, A: epsilon}
    th1 = Phase(0, 1, p1 * sp.cos(x) + q1 * sp.sin(x))
    Th = Phase(0, 1, Theta0 + A * sp.cos(x))
    devp = Phase(0, 0, e0 + Ec * sp.cos(x) + Es * sp.sin(x))
    functions = {paper.theta1: th1, paper.Theta: Th, paper.eps_n: devp}
    res = hb.residual(devp, mea_k, functions, nu, w, 2)
    h = harmonics(res, nmax=0)
    mean = sp.solve(order_part(h[0], epsilon, 2), e0)[0]
    dv[e0] = simplify_rational(mean.subs(dv).subs({p1: sol[p1], q1: sol[q1], Theta0: -gamma_mean * nu / k}))
    return {kk: simplify_rational(v) for kk, v in dv.items()}


def regime_2(D: Derivation, d2: Derivation, eqs: dict) -> None:
    raw = d2.results["rates_raw"]
    first = _hb_2(D, eqs, with_C=False)
    second = _hb_2(D, eqs, with_C=True)
    if simplify_rational(first["F_sq"] - regime2_F_sq(d2)) != 0:
        raise AssertionError("regime 2 without C must reproduce regime2's amplitude parametrisation")
    for variant, sol in (("consistent", first), ("second-order", second)):
        dv = _deviation_2(eqs["mea_k"], sol)
        s1 = {kk: v for kk, v in sol.items() if isinstance(kk, sp.Symbol)}
        s_omega = {p1: sol[p1], q1: sol[q1], Theta0: -gamma_mean * nu / k}
        nu_ = sp.Symbol("_nu")
        rates = {}
        for name, tot in raw.items():
            if name.startswith("w1"):
                e = tot.subs({**s1, **dv}).subs(s1)
            else:
                e = tot.subs({**s_omega, **{kk: v.subs(nu, nu_) for kk, v in dv.items()}}).subs(nu_, nu)
            rates[name] = simplify_rational(e.subs(Kd, Kbar))
        rates, note = energy_rates(rates, sol, dv, variant, regime="2")
        D.step(f"regime 2: {variant} rates", note + "; oscillator 1 as functions of A, the Omega-set of A and nu",
               **rates, eps_mean=dv[e0])
        # Theta_0 from the mean of (mna): C has no mean part, so Theta_0 = -<gamma> nu/k as in regime2
        D.results[f"2_{variant}"] = {"sol": sol, "dev": dv, "rates": rates, "eps_amp": _amplitude(dv),
                                     "Theta0_of_nu": -gamma_mean * nu / k}
    D.results["eff_2"] = effective_damping(Kbar + k)


def regime2_F_sq(d2: Derivation) -> sp.Expr:
    return d2.product("F_sq")


def derive(red: Derivation, reg1: Derivation, d1b: Derivation, d2: Derivation) -> Derivation:
    """Where it starts: the Omega-set average of (motn) to delta^2 (``red``, step "average (motn) over the
    Omega-set"), from which step 1 writes the second-order equations (checked against (motn) minus its
    average); the harmonic balances start from (mnr1) (``reg1``), (m1a), (mna) and the deviation equation with
    the k-coupling kept (``red``), with the closure C added to the residual in the ansatz's terms (it acts on
    the oscillating part of Theta, not a function of Theta(tau)); the rates reuse the averaged power terms,
    eta's oscillation and the amplitude parametrisation of the first-order regimes (``d1b``, ``d2``)."""
    D = Derivation("(d) Beyond the paper: sum rules by construction and the O(sigma_gamma^2) reduction")
    second_order_equations(D, red)
    mean_of_deviations(D)
    correlation_closure(D)
    sigma_expansion(D)
    regime_1b(D, d1b, reg1.results["mnr1"], red.results["mea_k"])
    regime_2(D, d2, red.results)
    return D
