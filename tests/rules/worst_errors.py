"""Print the worst error per (op, rule) over the full test grid, as a markdown table.

    .venv/bin/python tests/rules/worst_errors.py [--quick]

Rows cover every (op, rule) pair the tests in tests/rules check: the one-input grid of
grid.py (full sigma grid; --quick: the default-run sigmas only), the multi-input grid of
grid2.py, the exact rule's delta method, the Dorn / program-level claims, comparisons of
smoothed values, the explicit hard scenarios of test_rules_hard.py, and mc(16).
- worst abs err E: max |E_shd - E_ref| over the pair's points;
- worst rel err Var: max |Var_shd - Var_ref| / max(Var_ref, 1e-13 scale^2) (the test's own
  absolute floor, so variances that are ~0 relative to the scale do not dominate);
- where: the point of the worst E error and of the worst Var error, and the number of points
  outside the tolerance ("fail") out of the total. NaN/inf mismatches count as inf error.
For mc rows the error is that of the average over R replicates (a statistical quantity).
"""
from __future__ import annotations

import math
import os
import sys
import warnings

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import numpy as np  # noqa: E402

import checks  # noqa: E402
import grid  # noqa: E402
import grid2  # noqa: E402
from quad import gauss_moments, shd1  # noqa: E402


def _errs(mean, var, ref):
    def diff(a, b):
        if a == b or (math.isnan(a) and math.isnan(b)):
            return 0.0
        d = abs(a - b)
        return d if math.isfinite(d) else math.inf
    de = diff(float(mean), ref.E)
    dv = diff(float(var), ref.Var)
    scale = ref.scale if math.isfinite(ref.scale) else 0.0
    floor = max(abs(ref.Var), 1e-13 * scale * scale) if math.isfinite(ref.Var) else 0.0
    rv = dv / floor if floor > 0 else (0.0 if dv == 0 else math.inf)
    return de, rv


class Row:
    def __init__(self, op, rule):
        self.op, self.rule = op, rule
        self.e, self.v, self.we, self.wv = 0.0, 0.0, "", ""
        self.n = self.fails = 0
        self.crash = None

    def add(self, de, rv, where, ok):
        self.n += 1
        self.fails += 0 if ok else 1
        if de > self.e or (de == self.e and not self.we):
            self.e, self.we = de, where
        if rv > self.v or (rv == self.v and not self.wv):
            self.v, self.wv = rv, where

    def line(self):
        where = self.crash or f"E @ {self.we}; Var @ {self.wv}; {self.fails}/{self.n} fail"
        op = self.op.replace("|", "\\|")
        return f"| {op} | {self.rule} | {self.e:.2e} | {self.v:.2e} | {where} |"


def unary_rows(quick):
    rows = []
    for case in grid.CASES:
        sigmas = case.sigmas if quick else sorted(set(case.sigmas) | set(case.sigmas_full))
        for rule in case.rules:
            row = Row(case.op + (f" ({case.note})" if case.note else ""), rule)
            try:
                for s in sigmas:
                    for p in grid.run_case(case, rule, s):
                        de, rv = _errs(p.mean, p.var, p.ref)
                        row.add(de, rv, f"mu={p.mu:g}, s={s:g}", p.msg is None)
            except Exception as ex:  # a crashing rule is a row too
                row.crash = f"CRASH {type(ex).__name__}: {ex}"
            rows.append(row)
    return rows


def binary_rows(quick):
    rows = []
    for case in grid2.CASES2:
        sigmas = case.sigmas[:case.quick] if quick else case.sigmas
        for rule in case.rules:
            row = Row(case.op + (f" ({case.kind})" if case.kind != "exact" else ""), rule)
            try:
                for sig in sigmas:
                    for p in grid2.run_case2(case, rule, sig):
                        de, rv = _errs(p.mean, p.var, p.ref)
                        loc = ", ".join(f"{k}={p.means[k]:g}/{sig[k]:g}" for k in p.means)
                        row.add(de, rv, loc, p.msg is None)
            except Exception as ex:
                row.crash = f"CRASH {type(ex).__name__}: {ex}"
            rows.append(row)
    return rows


def record_rows(records, suffix=""):
    rows = {}
    for label, rule, de, rv, where, ok in records:
        key = (label.split(" |")[0] + suffix, rule)
        rows.setdefault(key, Row(*key)).add(de, rv, where.split(" shd=")[0], ok)
    return list(rows.values())


def program_rows():
    """Dorn / Gaussian program-level claims (docs/smoothing.md#dorn; test_rules_programs.py)."""
    import test_rules_programs as tp

    rows = []
    for rule in ("dorn", "gaussian", "gaussian:rho=affine"):
        row = Row("((2x)^2 + cos y) z^2 mean (exact class)", rule)
        for point in tp.XYZ_POINTS:
            e, _ = tp._run(tp.DORN_CLASS[0], rule, point)
            want = tp._e_gauss(point)
            row.add(abs(e - want), 0.0, f"m={point[0]}, s={point[1]}",
                    abs(e - want) <= 1e-13 * max(1.0, abs(want)))
        rows.append(row)
    row = Row("(2x+y)^2 + cos(y-2x)) z^2 mean (exact class)", "gaussian")
    for point in tp.XYZ_POINTS:
        (mx, my, mz), (sx, sy, sz) = point
        e, _ = tp._run("float a = 2.0 * x + y; return (a * a + cos(y - 2.0 * x)) * (z * z);",
                       "gaussian", point)
        va = 4 * sx * sx + sy * sy
        want = (((2 * mx + my) ** 2 + va) + math.cos(my - 2 * mx) * math.exp(-0.5 * va)) * (mz * mz + sz * sz)
        row.add(abs(e - want), 0.0, f"m={point[0]}, s={point[1]}", abs(e - want) <= 1e-13 * max(1, abs(want)))
    rows.append(row)
    for rule, exact in (("gaussian:rho=affine", True), ("gaussian", False)):
        row = Row("affine program 8x+2y-z Var" + ("" if exact else " (rho=0: info)"), rule)
        for point in tp.XYZ_POINTS:
            (mx, my, mz), (sx, sy, sz) = point
            e, v = tp._run(tp.AFFINE_BODY, rule, point)
            want = 64 * sx * sx + 4 * sy * sy + sz * sz
            row.add(abs(e - (8 * mx + 2 * my - mz)), abs(v - want) / want, f"m={point[0]}, s={point[1]}",
                    (abs(v - want) <= 1e-12 * want) or not exact)
        rows.append(row)
    for rule, want_fn in (("gaussian", lambda s: 0.0), ("dorn", lambda s: (2 * s) ** 2)):
        row = Row("x - x Var" + (" (= (2 sigma)^2, the documented weakness)" if rule == "dorn" else " (= 0)"), rule)
        for s in (1e-6, 0.5, 30.0):
            m, v = shd1("x - x", rule, s, [0.3])
            want = want_fn(s)
            rv = abs(v[0] - want) / want if want else abs(v[0])
            row.add(abs(m[0]), rv, f"s={s:g}", rv <= 1e-14)
        rows.append(row)
    mus = np.linspace(-3.0, 3.0, 13)
    truth = np.array([gauss_moments(lambda x: math.sin(x * x), mu, 0.25).E for mu in mus])
    for rule, bound in (("gaussian", 0.05), ("dorn", None)):
        m, _ = shd1("sin(x * x)", rule, 0.25, mus)
        row = Row("sin(x^2), sigma=0.25 (Fig. 3; info)", rule)
        for mu, a, t in zip(mus, m, truth):
            row.add(abs(a - t), 0.0, f"mu={mu:g}", bound is None or abs(a - t) <= bound)
        rows.append(row)
    return rows


def mc_rows():
    import test_rules_mc as tm

    rows = []
    n, r = 16, 2000
    for expr, mu, s in tm.MC_OPS:
        ref = tm._truth(expr, mu, s)
        m, v = tm.replicates(expr, n, s, mu, r)
        de = abs(m.mean() - ref.E)
        want_v = (n - 1) / n * ref.Var
        rv = abs(v.mean() - want_v) / want_v if want_v else abs(v.mean())
        ok = de <= 5 * math.sqrt(ref.Var / (n * r)) + 1e-14 and \
            abs(v.mean() - want_v) <= 5 * v.std() / math.sqrt(r) + 1e-14
        row = Row(expr + " (mean of R=2000)", "mc:16")
        row.add(de, rv, f"mu={mu:g}, s={s:g}", ok)
        rows.append(row)
    return rows


def hard_rows():
    """test_rules_hard.py: the explicit hard scenarios (grid cases at their own means), exp
    near overflow / underflow, and squares at sigma -> 0."""
    import test_rules_hard as th
    from quad import exp_moments

    rows = []
    for sid, op, rule, note, mus, sigmas in th.SCENARIOS:
        case = th.find(op, rule, note)
        row = Row(f"{op} (hard: {sid})", rule)
        try:
            for s in sigmas:
                for p in grid.run_case(case, rule, s, mus):
                    de, rv = _errs(p.mean, p.var, p.ref)
                    row.add(de, rv, f"mu={p.mu:g}, s={s:g}", p.msg is None)
        except Exception as ex:
            row.crash = f"CRASH {type(ex).__name__}: {ex}"
        rows.append(row)
    for expr, k, pts in (("exp(x)", 1.0, th.NEAR_OVERFLOW + [(-1e6, 100.0), (-1000.0, 30.0), (-800.0, 27.0)]),
                         ("exp2(x)", math.log(2.0), [(-1e6, 100.0), (-1000.0, 30.0), (-800.0, 27.0)])):
        row = Row(f"{expr} (hard: near overflow / underflow)", "gaussian")
        for mu, s in pts:
            m, v = shd1(expr, "gaussian", s, [mu])
            ref = exp_moments(mu, s, k)
            de, rv = _errs(m[0], v[0], ref)
            ok = (not math.isnan(v[0])) and (v[0] == ref.Var or abs(v[0] - ref.Var) <= 1e-9 * ref.Var + 1e-300) \
                and (m[0] == ref.E or abs(m[0] - ref.E) <= 1e-9 * ref.E)
            row.add(de, rv, f"mu={mu:g}, s={s:g}", ok)
        rows.append(row)
    for expr, mus in (("x * x", [1e155, 3.0]), ("exp(x) * exp(x)", [355.0, 1.0])):
        row = Row(f"{expr} (hard: sigma=1e-200, Var must be 0)", "gaussian")
        m, v = shd1(expr, "gaussian", 1e-200, mus)
        for mu, a, b in zip(mus, m, v):
            row.add(0.0, math.inf if math.isnan(b) else abs(b), f"mu={mu:g}", b == 0.0)
        rows.append(row)
    return rows


def composition_rows():
    """test_rules_programs.py: comparisons / logic of smoothed values (Phi of the moments)."""
    import test_rules_programs as tp

    rows = []
    for expr, moments, c in [p.values[:3] for p in _params_of(tp.test_comparison_of_a_smoothed_value, 3)]:
        row = Row(f"{expr} (P = Phi((c - E)/sd) of the smoothed operand)", "gaussian")
        for mu, s in ((0.5236, 0.3), (0.9, 0.3), (-0.2, 0.05)):
            e, v = moments(mu, s)
            p = tp._phi_cdf((c - e) / math.sqrt(v))
            m, var = shd1(expr, "gaussian", s, [mu])
            row.add(abs(m[0] - p), abs(var[0] - p * (1 - p)) / (p * (1 - p)), f"mu={mu:g}, s={s:g}",
                    abs(m[0] - p) <= 1e-12 and abs(var[0] - p * (1 - p)) <= 1e-12)
        rows.append(row)
    return rows


def _params_of(test_fn, n):
    """The pytest.mark.parametrize argument tuples of a test (the first decorator's)."""
    for mark in getattr(test_fn, "pytestmark", []):
        if mark.name == "parametrize" and len(mark.args[0].split(",")) == n:
            return [type("P", (), {"values": tuple(v)}) for v in mark.args[1]]
    return []


def main(argv):
    quick = "--quick" in argv
    warnings.simplefilter("ignore")
    np.seterr(all="ignore")
    rows = unary_rows(quick) + binary_rows(quick)
    rows += record_rows(checks.delta_records(), " (E=f(mu), Var=f'^2 v)")
    rows += record_rows(checks.delta_bound_records(), " (vs Gaussian truth)")
    rows += program_rows()
    rows += composition_rows()
    rows += hard_rows()
    rows += mc_rows()
    print("| op | rule | worst abs err E | worst rel err Var | where |")
    print("|---|---|---:|---:|---|")
    for row in rows:
        print(row.line())
    total = sum(r.n for r in rows)
    fails = sum(r.fails for r in rows)
    crashes = sum(1 for r in rows if r.crash)
    print(f"\n{len(rows)} (op, rule) rows, {total} points, {fails} outside tolerance, "
          f"{crashes} crashed.")


if __name__ == "__main__":
    main(sys.argv[1:])
