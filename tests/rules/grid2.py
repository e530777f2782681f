"""Test grid for ops with more than one random input (independent Gaussian inputs), with
nested-quadrature or Gauss-Hermite references. Shared by the tests and worst_errors.py."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable


from quad import (EXACT, Moments, SQRT3, Tol, check, gauss2_hermite, gauss2_moments,
                  gauss_moments, kernel_moments, ndtr, phi, shd_moments)


@dataclass
class Case2:
    op: str
    src: str
    rules: tuple
    ref: Callable  # (means: dict, sigmas: dict) -> Moments
    sigmas: tuple  # of {input: sigma}
    means: tuple  # of {input: mean}
    tol: Tol = EXACT
    kind: str = "exact"
    valid: Callable = lambda m, s: True  # the rule's documented domain (approx rules)
    extra: Callable | None = None  # (m, s) -> extra absolute (E, Var) tolerance
    note: str = ""
    quick: int = 3  # the first `quick` sigma settings run by default, the rest are slow

    def ident(self, rule):
        return f"{self.op}[{rule}]"


CASES2: list[Case2] = []


def add(c: Case2) -> Case2:
    CASES2.append(c)
    return c


def src2(expr, names=("a", "b")):
    return "float main(%s) { return %s; }" % (", ".join(f"float {n}" for n in names), expr)


AB_SIGMAS = ({"a": 1e-3, "b": 0.02}, {"a": 0.3, "b": 0.1}, {"a": 1.0, "b": 2.0},
             {"a": 10.0, "b": 0.5}, {"a": 1e-6, "b": 1e-6})
AB_MEANS = ({"a": -1.0, "b": 4.0}, {"a": 0.3, "b": 0.3}, {"a": 0.3, "b": 0.31},
            {"a": 1000.0, "b": 1000.5}, {"a": 2.0, "b": -0.5})


def _gh(f, n=24):
    return lambda m, s: gauss2_hermite(f, m["a"], s["a"], m["b"], s["b"], n=n)


# ---- affine and product: exact for independent Gaussians ------------------------------------------
add(Case2("a+b", src2("a + b"), ("gaussian", "gaussian:rho=affine", "exact"),
          _gh(lambda a, b: a + b), AB_SIGMAS, AB_MEANS))
add(Case2("a-b", src2("a - b"), ("gaussian", "gaussian:rho=affine", "exact"),
          _gh(lambda a, b: a - b), AB_SIGMAS, AB_MEANS))
add(Case2("a*b", src2("a * b"), ("gaussian", "gaussian:rho=affine"),
          _gh(lambda a, b: a * b), AB_SIGMAS, AB_MEANS))
add(Case2("2a-3b+1", src2("2.0 * a - 3.0 * b + 1.0"), ("gaussian", "exact"),
          _gh(lambda a, b: 2.0 * a - 3.0 * b + 1.0), AB_SIGMAS, AB_MEANS))


# ---- division: A * box(1/B) (docs/smoothing.md#gaussian) -------------------------------------
def _box_recip(mb, sb):
    h = min(SQRT3 * sb, 0.5 * abs(mb))
    return kernel_moments(lambda x: 1.0 / x, mb, h, "box")


def div_box_ref(m, s):
    """A R with R = 1/B under the adaptive box, A independent of R: E = mu_a E_R,
    Var = mu_a^2 Var_R + v_a E[R^2] (exact for that model)."""
    r = _box_recip(m["b"], s["b"])
    va = s["a"] ** 2
    return Moments(m["a"] * r.E, m["a"] ** 2 * r.Var + va * r.E2)


add(Case2("a/b", src2("a / b"), ("gaussian", "box", "gaussian:rho=affine"), div_box_ref,
          AB_SIGMAS, AB_MEANS, note="the A * box(1/B) model, exact for independent A, B"))


def div_gauss8_ref(m, s):
    """The Gaussian integral over mu_b +- 8 sigma_b (the reference for docs/smoothing.md#gaussian
    and #box-and-tent)."""
    r = gauss_moments(lambda x: 1.0 / x, m["b"], s["b"], zlo=-8.0, zhi=8.0)
    va = s["a"] ** 2
    return Moments(m["a"] * r.E, m["a"] ** 2 * r.Var + va * r.E2)


add(Case2("a/b vs Gaussian", src2("a / b"), ("gaussian",), div_gauss8_ref,
          ({"a": 0.3, "b": 0.4}, {"a": 0.1, "b": 0.05}, {"a": 1e-3, "b": 1e-3}),
          ({"a": 0.5, "b": 4.0}, {"a": 2.0, "b": -4.0}, {"a": -1.0, "b": 10.0},
           {"a": 3.0, "b": 0.5}),
          tol=Tol(e_atol=0.0, e_rtol=5e-4, v_rtol=0.05, v_afloor=0.0,
                  why="docs/smoothing.md#gaussian: t = sigma_b/|mu_b| = 0.1: E within 4e-4, Var within 4%"),
          kind="approx", valid=lambda m, s: s["b"] / abs(m["b"]) <= 0.1))


# ---- min, max (Clark), comparisons, step --------------------------------------------------------------
def _nested(f, kinks=None, outer_breaks=()):
    return lambda m, s: gauss2_moments(f, m["a"], s["a"], m["b"], s["b"], kinks,
                                       outer_breaks=outer_breaks)


add(Case2("max(a,b)", src2("max(a, b)"), ("gaussian", "gaussian:rho=affine"),
          _nested(max, lambda a: [a]), AB_SIGMAS, AB_MEANS, quick=2))
add(Case2("min(a,b)", src2("min(a, b)"), ("gaussian", "gaussian:rho=affine"),
          _nested(min, lambda a: [a]), AB_SIGMAS, AB_MEANS, quick=2))


def _prob_ref(upper):
    """P(A < B) (upper: P(A > B)) for independent A, B: the indicator of D = A - B ~
    N(mu_a - mu_b, v_a + v_b) by split quad (the window widens to reach a far edge), and its
    complement likewise, so Var = P (1 - P) keeps both tails."""
    def ref(m, s):
        md, sd = m["a"] - m["b"], math.hypot(s["a"], s["b"])
        p = gauss_moments(lambda d: 1.0 if (d > 0 if upper else d < 0) else 0.0, md, sd, (0.0,)).E
        q = gauss_moments(lambda d: 0.0 if (d > 0 if upper else d < 0) else 1.0, md, sd, (0.0,)).E
        return Moments(p, p * q)
    return ref


for name, sym, upper in [("lt", "<", False), ("le", "<=", False), ("gt", ">", True),
                         ("ge", ">=", True)]:
    add(Case2(f"{name}(a,b)", src2(f"a {sym} b ? 1.0 : 0.0"), ("gaussian", "gaussian:rho=affine"),
              _prob_ref(upper), AB_SIGMAS, AB_MEANS))
add(Case2("step(a,b)", src2("step(a, b)"), ("gaussian", "gaussian:rho=affine"),
          _prob_ref(False), AB_SIGMAS, AB_MEANS, note="step(e, x) = [x >= e] = P(a <= b)"))


# ---- logic of independent events (exact) ---------------------------------------------------------------
def _logic_ref(kind):
    def ref(m, s):
        p1 = ndtr((0.0 - m["a"]) / s["a"])  # P(a < 0)
        q1 = ndtr((m["a"] - 0.0) / s["a"])
        p2 = ndtr((1.0 - m["b"]) / s["b"])  # P(b < 1)
        q2 = ndtr((m["b"] - 1.0) / s["b"])
        if kind == "and":
            p, q = p1 * p2, 1.0 - p1 * p2
        elif kind == "or":
            p, q = 1.0 - q1 * q2, q1 * q2
        else:  # not (a < 0)
            p, q = q1, p1
        return Moments(p, p * q)
    return ref


LOGIC_MEANS = ({"a": -1.0, "b": 4.0}, {"a": 0.0, "b": 1.0}, {"a": 0.3, "b": 0.31},
               {"a": 2.0, "b": -0.5})
add(Case2("and", src2("(a < 0.0 && b < 1.0) ? 1.0 : 0.0"), ("gaussian",), _logic_ref("and"),
          AB_SIGMAS, LOGIC_MEANS))
add(Case2("or", src2("(a < 0.0 || b < 1.0) ? 1.0 : 0.0"), ("gaussian",), _logic_ref("or"),
          AB_SIGMAS, LOGIC_MEANS))
add(Case2("not", src2("!(a < 0.0) ? 1.0 : 0.0"), ("gaussian",), _logic_ref("not"),
          AB_SIGMAS, LOGIC_MEANS))


# ---- select with an independent condition: an exact mixture (docs/smoothing.md#logic-and-select)
def select_mix_ref(m, s):
    p = gauss_moments(lambda u: 1.0 if u < 0.3 else 0.0, m["u"], s["u"], (0.3,)).E
    q = gauss_moments(lambda u: 0.0 if u < 0.3 else 1.0, m["u"], s["u"], (0.3,)).E
    e = p * m["a"] + q * m["b"]
    var = p * (s["a"] ** 2 + (m["a"] - e) ** 2) + q * (s["b"] ** 2 + (m["b"] - e) ** 2)
    return Moments(e, var)


USIG = tuple(dict(u=su, **d) for su in (1e-3, 0.3, 3.0) for d in AB_SIGMAS[:4])
UMEANS = tuple(dict(u=mu, **d) for mu in (0.3, 0.0, 2.0) for d in AB_MEANS)
add(Case2("select(u<0.3,a,b)", src2("u < 0.3 ? a : b", ("u", "a", "b")), ("gaussian",),
          select_mix_ref, USIG, UMEANS))


# ---- select with a Gaussian condition (approximate: the rule assumes independence) ----------------------
def _stein_select(m, s, a_of, b_of, g_of):
    """The exact rule of docs/smoothing.md#logic-and-select for select(g > 0, a, b), with (a, g)
    and (b, g) jointly Gaussian, a, b, g affine in the inputs: a_of etc. give (mean, {input: gradient})."""
    (ma, ga), (mb, gb), (mg, gg) = a_of(m), b_of(m), g_of(m)
    cov = lambda x, y: sum(x[k] * y.get(k, 0.0) * s[k] ** 2 for k in x)  # noqa: E731
    va, vb, vg = cov(ga, ga), cov(gb, gb), cov(gg, gg)
    ca, cb = cov(ga, gg), cov(gb, gg)
    sg = math.sqrt(vg)
    z = mg / sg
    p, dens = ndtr(z), phi(z)
    e = ma * p + mb * (1.0 - p) + (ca - cb) * dens / sg
    e2 = ((ma * ma + va) * p + (mb * mb + vb) * (1.0 - p) + 2.0 * (ma * ca - mb * cb) * dens / sg
          - (ca * ca - cb * cb) / vg * z * dens)
    mix_e = ma * p + mb * (1.0 - p)
    mix_var = p * va + (1.0 - p) * vb + p * (1.0 - p) * (ma - mb) ** 2
    return Moments(e, e2 - e * e), Moments(mix_e, mix_var)


def _select_gauss(a_of, b_of, g_of):
    """Tolerance = the terms the independent-mixture rule leaves out (the Stein terms):
    |E_stein - E_mix| and |Var_stein - Var_mix| (times 1.01), plus the exact tolerance."""
    def extra(m, s):
        st, mix = _stein_select(m, s, a_of, b_of, g_of)
        return 1.01 * abs(st.E - mix.E), 1.01 * abs(st.Var - mix.Var)
    return extra


SEL_SIG = ({"a": 0.05, "b": 0.2}, {"a": 0.3, "b": 1.0}, {"a": 1.0, "b": 0.1})
SEL_MEANS = ({"a": 0.3, "b": 1.0}, {"a": 0.5, "b": -2.0}, {"a": -1.0, "b": 0.0},
             {"a": 2.0, "b": 1000.0})
add(Case2("select(a>0.3,a,b)", src2("a > 0.3 ? a : b"), ("gaussian",),
          _nested(lambda a, b: a if a > 0.3 else b, outer_breaks=(0.3,)), SEL_SIG, SEL_MEANS,
          kind="approx",
          extra=_select_gauss(lambda m: (m["a"], {"a": 1.0}), lambda m: (m["b"], {"b": 1.0}),
                              lambda m: (m["a"] - 0.3, {"a": 1.0})),
          note="docs/smoothing.md#gaussian: error = the Stein terms the mixture omits"))
add(Case2("select(x>0,x,-x)", "float main(float x) { return x > 0.0 ? x : -x; }", ("gaussian",),
          lambda m, s: gauss_moments(abs, m["x"], s["x"], (0.0,)),
          ({"x": 1e-3}, {"x": 0.3}, {"x": 1.0}), ({"x": 0.0}, {"x": 0.2}, {"x": -1.0}, {"x": 3.0}),
          kind="approx",
          extra=_select_gauss(lambda m: (m["x"], {"x": 1.0}), lambda m: (-m["x"], {"x": -1.0}),
                              lambda m: (m["x"], {"x": 1.0})),
          note="|x| as a select; docs/smoothing.md#gaussian: error = the Stein terms"))


# ---- select with a Gaussian condition under rho=affine: Stein's lemma, exact for affine sides -----
add(Case2("select(a>0.3,a,b)", src2("a > 0.3 ? a : b"), ("gaussian:rho=affine",),
          _nested(lambda a, b: a if a > 0.3 else b, outer_breaks=(0.3,)), SEL_SIG, SEL_MEANS,
          note="docs/smoothing.md#gaussian: the Stein select"))
add(Case2("select(x>0,x,-x)", "float main(float x) { return x > 0.0 ? x : -x; }",
          ("gaussian:rho=affine",), lambda m, s: gauss_moments(abs, m["x"], s["x"], (0.0,)),
          ({"x": 1e-3}, {"x": 0.3}, {"x": 1.0}), ({"x": 0.0}, {"x": 0.2}, {"x": -1.0}, {"x": 3.0}),
          note="|x| as a select: E = 0.798 at mu = 0, sigma = 1"))
add(Case2("select(a>b,a,b)", src2("a > b ? a : b"), ("gaussian:rho=affine",),
          _nested(max, lambda a: [a]), AB_SIGMAS, AB_MEANS, quick=2,
          note="max(a, b) as a select: Clark's max"))
add(Case2("select(2a<1-b,b-a,3a)", src2("2.0 * a < 1.0 - b ? b - a : 3.0 * a"),
          ("gaussian:rho=affine",),
          _nested(lambda a, b: b - a if 2.0 * a < 1.0 - b else 3.0 * a,
                  lambda a: [1.0 - 2.0 * a]), SEL_SIG, SEL_MEANS, quick=2,
          note="both sides and the margin affine in two inputs"))


# ---- atan2 (8x8 Gauss-Hermite, approximate) ------------------------------------------------------------
def _atan2_valid(m, s):
    """Documented domain: sigma <= 0.3 and the footprint (8 sigma) away from the origin and
    from the branch cut (the negative x axis)."""
    sm = max(s["a"], s["b"])
    dist = abs(m["a"]) if m["b"] < 0 else math.hypot(m["a"], m["b"])
    return sm <= 0.3 and dist >= 8.0 * sm


add(Case2("atan2(a,b)", src2("atan(a, b)"), ("gaussian", "gaussian:rho=affine"),
          _nested(math.atan2, outer_breaks=(0.0,)),
          ({"a": 1e-3, "b": 1e-3}, {"a": 0.05, "b": 0.1}, {"a": 0.1, "b": 0.3}, {"a": 0.3, "b": 0.3}),
          ({"a": 1.0, "b": 2.0}, {"a": 0.5, "b": -3.0}, {"a": -2.0, "b": 0.1}, {"a": 3.0, "b": 3.0},
           {"a": -4.0, "b": -1.0}, {"a": 3.0, "b": -5.0}),
          tol=Tol(e_atol=5e-10, e_rtol=0.0, v_rtol=1e-8, v_afloor=0.0, v_atol=5e-10,
                  why="Gauss-Hermite like atan (docs/smoothing.md#atan-atan2): <= ~4e-10, sigma <= 0.3, "
                      "footprint away from the origin and the branch cut"),
          kind="approx", valid=_atan2_valid))


# ---- mod with a random divisor (approximate) ------------------------------------------------------------
def mod_ab_ref(m, s):
    """mod(A, B), independent: nested quad, outer over B, inner over A split at multiples of b."""
    ma, sa, mb, sb = m["a"], s["a"], m["b"], s["b"]

    def kinks(b):
        lo, hi = ma - 12.5 * sa, ma + 12.5 * sa
        k0, k1 = sorted((math.floor(lo / b), math.floor(hi / b) + 1))
        return [k * b for k in range(k0, k1 + 1)]
    return gauss2_moments(lambda b, a: a - b * math.floor(a / b), mb, sb, ma, sa, kinks)


MOD_TOL = Tol(e_atol=0.0, e_rtol=0.03, v_rtol=0.0, v_afloor=0.09,
              why="docs/smoothing.md#gaussian: the linearised-ratio rule, measured within 2.2% (of E2) for "
                  "sigma_b/|mu_b| <= 0.033, |mu_a/mu_b| <= 10; 3% of scale on E, 9% of scale^2 "
                  "on Var (= dE2 + 2|E| dE)")
add(Case2("mod(a,b)", src2("mod(a, b)"), ("gaussian",), mod_ab_ref,
          ({"a": 0.5, "b": 0.1}, {"a": 0.2, "b": 0.05}, {"a": 0.3, "b": 0.02}, {"a": 0.01, "b": 0.06}),
          ({"a": 30.0, "b": 3.0}, {"a": 7.0, "b": 2.5}, {"a": -4.0, "b": 3.0}, {"a": 1.3, "b": 2.0}),
          tol=MOD_TOL, kind="approx",
          valid=lambda m, s: s["b"] / abs(m["b"]) <= 0.0334 and abs(m["a"] / m["b"]) <= 10.0))


# ---- clamp with random bounds (approximate: Clark max, then min as if Gaussian) ----------------------------
CLAMP_TOL = Tol(e_atol=0.0, e_rtol=0.06, v_rtol=0.0, v_afloor=0.3,
                why="Clark's max then min re-Gaussianises the max (docs/smoothing.md#min-and-max: 'applied "
                    "pairwise, re-Gaussianises at each step'). No bound is documented; this is "
                    "a regression guard at the measured worst x 1.3 (4.6% of scale on E, 22.5% "
                    "of scale^2 on Var, at sigma_x = 1 spanning the whole clamp interval)")
CLAMP_SIG = ({"a": 1e-3, "b": 1e-3}, {"a": 0.1, "b": 0.05}, {"a": 0.3, "b": 0.3}, {"a": 1.0, "b": 0.2})
CLAMP_MEANS = ({"a": 0.5, "b": 0.0}, {"a": -1.0, "b": 0.2}, {"a": 0.9, "b": 0.1},
               {"a": 2.0, "b": -0.5}, {"a": 0.3, "b": 0.3})
add(Case2("clamp(a,b,1)", src2("clamp(a, b, 1.0)"), ("gaussian",),
          _nested(lambda a, b: min(max(a, b), 1.0), lambda a: [a], outer_breaks=(1.0,)),
          CLAMP_SIG, CLAMP_MEANS, tol=CLAMP_TOL, kind="approx", quick=1))
add(Case2("clamp(a,0,b)", src2("clamp(a, 0.0, b)"), ("gaussian",),
          _nested(lambda a, b: min(max(a, 0.0), b), lambda a: [max(a, 0.0)], outer_breaks=(0.0,)),
          tuple(CLAMP_SIG), tuple({"a": d["a"], "b": d["b"] + 1.0} for d in CLAMP_MEANS),
          tol=CLAMP_TOL, kind="approx", quick=1))


# ---- running --------------------------------------------------------------------------------------------
@dataclass
class Point2:
    means: dict
    sigmas: dict
    mean: float
    var: float
    ref: Moments
    msg: str | None


_REF2: dict = {}


def reference2(case: Case2, m: dict, sig: dict) -> Moments:
    """case.ref, memoised (the rules of a case share its reference)."""
    key = (id(case), tuple(sorted(m.items())), tuple(sorted(sig.items())))
    if key not in _REF2:
        _REF2[key] = case.ref(m, sig)
    return _REF2[key]


def run_case2(case: Case2, rule: str, sig: dict) -> list[Point2]:
    means = [m for m in case.means if case.valid(m, sig)]
    if not means:
        return []
    names = list(means[0])
    pts = {k: [m[k] for m in means] for k in names}
    got_m, got_v = shd_moments(case.src, rule, sig, pts)
    out = []
    for m, gm, gv in zip(means, got_m, got_v):
        ref = reference2(case, m, sig)
        extra = case.extra(m, sig) if case.extra else (0.0, 0.0)
        where = f"{case.src} [{rule}] means={m} sigmas={sig}"
        out.append(Point2(m, sig, float(gm), float(gv), ref, check(gm, gv, ref, case.tol, where, extra)))
    return out


def all_pairs2():
    return [(c, r) for c in CASES2 for r in c.rules]
