"""The stability sweep's machinery: lower each signature of hardcases.py under every rule,
evaluate the points in the interpreter (run-time sigma, and the constant-sigma form) and in C
(every signature one function of a few shared translation units, so gcc runs a few times),
and classify every (point, rule): NaN or infinity where the true smoothed value is finite,
interpreter/C disagreement beyond rounding, accuracy against the truth.

Used by bench/stability.py (the full sweep) and test_rules_stability.py (subsets).
"""
from __future__ import annotations

import hashlib
import math
import pickle
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import hardcases as H
from shd_lang.compile import compile_source
from shd_lang.dag import Dag
from shd_lang.diagnostics import CompileError
from shd_lang.interp import evaluate
from shd_lang.rules import registry
from shd_lang.rules.lower import LowerConfig, lower
from shd_lang.rules.schedule import RuleChoice, Schedule

MC_SWEEP = ("2", "32")
COMPOSITE_RULES = ("exact", "gaussian", "gaussian:rho=affine", "dorn", "box", "tent", "mc:4")
# interpreter vs C: the tolerance of tests/test_backend_c.py (libm and numpy may differ in
# the last ulp of a transcendental function; chains amplify that a little)
RTOL, ATOL = 1e-11, 1e-12
# accuracy: E relative to the scale max(|E|, sqrt(E2)); the standard deviation relative to
# itself, floored at 1e-8 of the scale (below that neither the truth nor any rule can
# resolve it: the input itself is rounded to a double)
SD_FLOOR = 1e-8
BINS = (1e-12, 1e-9, 1e-6, 1e-3, 1e-1)
BIN_NAMES = ("<=1e-12", "<=1e-9", "<=1e-6", "<=1e-3", "<=0.1", ">0.1")


def rules_of(sig: H.Sig) -> list[str]:
    """Every applicable rule choice: each registered rule, each value of its rho parameter,
    mc at the smallest and largest sample counts."""
    if sig.composite:
        return list(COMPOSITE_RULES)
    out = []
    for name in registry.rules_for(sig.op):
        rdef = registry.get(sig.op, name)
        if name == "mc":
            out += [f"mc:{n}" for n in MC_SWEEP]
        elif "rho" in rdef.params:
            out += [f"{name}:rho={r}" for r in rdef.params["rho"]]
        else:
            out.append(name)
    return out


# ---- programs --------------------------------------------------------------------------------
_DAGS: dict[str, Dag] = {}


def program_dag(text: str) -> Dag:
    if text not in _DAGS:
        _DAGS[text] = compile_source(text, "stability.shd")
    return _DAGS[text]


def _scaffold_ids() -> set[str]:
    dag = program_dag(H.SCAFFOLD)
    return {nid for nid, n in dag.nodes.items() if n.op not in ("input", "const")}


def schedule_for(sig: H.Sig, dag: Dag, rule: str, const: bool) -> Schedule:
    choice = RuleChoice.parse(rule)
    if sig.composite:
        pinned = set() if const else _scaffold_ids() & set(dag.nodes)
        return Schedule(choice, {nid: RuleChoice("gaussian") for nid in pinned})
    return Schedule(RuleChoice("gaussian"), {dag.outputs[0]: choice})


def lower_sig(sig: H.Sig, rule: str, sigmas=None, sample=None) -> Dag:
    """The smoothed program of `sig` under `rule`: run-time sigma form (sigmas None), or the
    constant-sigma form with {X, Y, Z: sigma}."""
    const = sigmas is not None
    dag = program_dag(sig.const_program() if const else sig.program())
    sched = schedule_for(sig, dag, rule, const)
    cfg = LowerConfig(sample_points=sample)
    return lower(dag, sched, sigmas if const else H.RANDOM, cfg).dag


def merge(dags: list[Dag]) -> Dag:
    """One DAG computing every output of `dags` (same inputs): nodes are interned by
    structure, so shared work appears once and the union stays topologically ordered."""
    nodes, spans, regions, outputs = {}, {}, {}, []
    for d in dags:
        for nid, node in d.nodes.items():
            nodes.setdefault(nid, node)
        spans.update(d.spans)
        regions.update(d.regions)
        outputs += d.outputs
    first = dags[0]
    return Dag(nodes, first.inputs, tuple(outputs), first.out_type, spans, first.entry, None,
               regions)


def runtime_inputs(cases: list[dict]) -> dict[str, np.ndarray]:
    arr = {k: np.array([c[k] for c in cases], dtype=np.float64) for k in H.INPUTS if k[0] != "e"}
    n = len(cases)
    for k in ("e1", "e2", "e3"):
        arr[k] = np.zeros(n)
    return arr


def sample_points(cases: list[dict], k: int = 16) -> dict[str, np.ndarray]:
    idx = np.linspace(0, len(cases) - 1, min(k, len(cases))).astype(int)
    return runtime_inputs([cases[i] for i in idx])


# ---- C: many programs per translation unit ------------------------------------------------------
def run_c(dags: list[Dag], inputs: list[dict]) -> list[np.ndarray]:
    """Build one library for all `dags` and evaluate each on its inputs (by input name)."""
    from cunits import Library

    lib = Library(dags)
    outs = []
    for k, inp in enumerate(inputs):
        n = len(next(iter(inp.values())))
        lanes = lib.layouts[k].varying
        outs.append(lib.run(k, np.stack([np.broadcast_to(inp[name], (n,)) for name, _ in lanes])))
    return outs


# ---- truth, cached on disk -------------------------------------------------------------------------
class TruthCache:
    """Truths by (signature, point), pickled under `directory` in a file named after the
    hash of the reference code (quad.py, hardcases.py), so an edit there recomputes them."""

    def __init__(self, directory: Path | None):
        path = None
        if directory is not None:
            here = Path(__file__).parent
            code = "".join((here / n).read_text() for n in ("quad.py", "hardcases.py"))
            path = Path(directory) / f"truth-{hashlib.blake2b(code.encode(), digest_size=6).hexdigest()}.pkl"
        self.path = path
        self.data: dict = {}
        self.dirty = False
        if path is not None and path.exists():
            with path.open("rb") as fh:
                self.data = pickle.load(fh)

    @staticmethod
    def key(sig: H.Sig, c: dict) -> str:
        text = sig.expr + "|" + ",".join(float(c[k]).hex() for k in sorted(c))
        return hashlib.blake2b(text.encode(), digest_size=12).hexdigest()

    def get(self, sig: H.Sig, c: dict):
        k = self.key(sig, c)
        if k not in self.data:
            with np.errstate(all="ignore"):
                self.data[k] = sig.truth(c)
            self.dirty = True
        return self.data[k]

    def save(self) -> None:
        if self.path is not None and self.dirty:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            tmp = self.path.with_suffix(".tmp")
            with tmp.open("wb") as fh:
                pickle.dump(self.data, fh)
            tmp.replace(self.path)
            self.dirty = False


# ---- results ---------------------------------------------------------------------------------------
@dataclass
class Tally:
    """Counts of one (op, rule) over its points."""

    tried: int = 0
    finite_e: int = 0  # points where the true E is finite
    finite_v: int = 0
    computed: int = 0  # points with a computed truth (accuracy measured)
    nan_interp: int = 0  # NaN/inf produced where the truth is finite (E or Var)
    nan_const: int = 0  # the same, constant-sigma form
    nan_c: int = 0
    nan_at_inf: int = 0  # NaN where the true value is infinite (it should saturate)
    disagree: int = 0  # interpreter vs C beyond rounding
    range_bad: int = 0  # E outside the op's range over the window, or Var above Popoviciu
    lower_error: str | None = None
    e_bins: list = field(default_factory=lambda: [0] * len(BIN_NAMES))
    s_bins: list = field(default_factory=lambda: [0] * len(BIN_NAMES))
    e_errs: list = field(default_factory=list)
    s_errs: list = field(default_factory=list)

    def add_err(self, which: str, err: float) -> None:
        err = min(err, 1e300)  # a truth of exactly 0 makes the relative error unbounded
        bins = self.e_bins if which == "e" else self.s_bins
        (self.e_errs if which == "e" else self.s_errs).append(err)
        for i, edge in enumerate(BINS):
            if err <= edge:
                bins[i] += 1
                return
        bins[-1] += 1

    def merge(self, o: "Tally") -> None:
        for k in ("tried", "finite_e", "finite_v", "computed", "nan_interp", "nan_const", "nan_c",
                  "nan_at_inf", "disagree", "range_bad"):
            setattr(self, k, getattr(self, k) + getattr(o, k))
        self.e_bins = [a + b for a, b in zip(self.e_bins, o.e_bins)]
        self.s_bins = [a + b for a, b in zip(self.s_bins, o.s_bins)]
        self.e_errs += o.e_errs
        self.s_errs += o.s_errs
        self.lower_error = self.lower_error or o.lower_error


@dataclass
class Finding:
    kind: str  # nan_interp | nan_const | nan_c | nan_at_inf | disagree | lower_error
    op: str
    sig: str
    rule: str
    case: dict
    got: tuple  # (mean, var) of the backend concerned (and C's for disagree)
    truth: tuple | None

    def line(self) -> str:
        c = ", ".join(f"{k}={v!r}" for k, v in self.case.items() if v != 0.0 or k in ("xm",))
        t = "" if self.truth is None else f" truth (E, Var) = ({self.truth[0]:.6g}, {self.truth[1]:.6g})"
        return f"{self.kind}: {self.sig} [{self.rule}] at {c}: got {self.got}{t}"


def _finite(x) -> bool:
    return bool(np.isfinite(x))


def _agree(a: float, b: float, mc: bool, scale: float, ulp_floor: float = 0.0) -> bool:
    """Equal NaN/inf pattern, and finite values within RTOL, ATOL (for Monte Carlo 1e-10 of
    the squared scale, as in tests/test_backend_c.py) plus `ulp_floor`."""
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    if math.isinf(a) or math.isinf(b):
        return a == b
    atol = ATOL + ulp_floor
    if mc:
        s = min(scale, 1e150)
        atol += 1e-10 * (1.0 + s * s)
    return abs(a - b) <= RTOL * max(abs(a), abs(b)) + atol


def classify(sig: H.Sig, rule: str, cases: list[dict], truths: list, interp: np.ndarray,
             c_out: np.ndarray | None, const: np.ndarray | None, tally: Tally,
             findings: list[Finding], plain: np.ndarray | None = None) -> None:
    """interp, c_out, const: (2, n) arrays (mean, var) for the points (const rows NaN where the
    constant-sigma form does not apply). plain: the unsmoothed program at the means; `exact`
    over plain values is the plain program's node, so its mean is NaN exactly where the plain
    shader's is (0/0 at a point), and that NaN is not counted against it."""
    mc = rule.startswith("mc")
    exact = rule == "exact" or rule.startswith("exact:")
    for i, c in enumerate(cases):
        t = truths[i]
        tally.tried += 1
        if t is None:
            fe = fv = sig.bounded
        else:  # the variance of an infinite value means nothing: Var counts where E is finite
            fe = t.defined and _finite(t.E)
            fv = fe and _finite(t.Var)
        tally.finite_e += fe
        tally.finite_v += fv
        tv = None if t is None else (t.E, t.Var)
        m, v = float(interp[0, i]), float(interp[1, i])

        plain_nan = exact and plain is not None and math.isnan(plain[i])

        def bad(mm, vv):
            if plain_nan and math.isnan(mm):
                return False
            return (fe and not _finite(mm)) or (fv and not _finite(vv))
        if bad(m, v):
            tally.nan_interp += 1
            findings.append(Finding("nan_interp", sig.op, sig.name, rule, c, (m, v), tv))
        if const is not None and not np.isnan(const[2, i]):
            cm, cv = float(const[0, i]), float(const[1, i])
            if bad(cm, cv):
                tally.nan_const += 1
                findings.append(Finding("nan_const", sig.op, sig.name, rule, c, (cm, cv), tv))
        if c_out is not None:
            xm, xv = float(c_out[0, i]), float(c_out[1, i])
            if bad(xm, xv):
                tally.nan_c += 1
                findings.append(Finding("nan_c", sig.op, sig.name, rule, c, (xm, xv), tv))
            scale = abs(m) + math.sqrt(abs(v)) if _finite(m) and _finite(v) else 0.0
            # a variance is only determined to the square of a few ulps of the mean (tan by
            # the kernel next to a pole: values 1e15 whose spread is 1/4, one ulp)
            u4 = 4.0 * math.ulp(max(abs(m), abs(xm))) if _finite(m) and _finite(xm) else 0.0
            vfloor = u4 * u4
            if not (_agree(m, xm, mc, scale) and _agree(v, xv, mc, scale, vfloor)):
                tally.disagree += 1
                findings.append(Finding("disagree", sig.op, sig.name, rule, c, (m, v, xm, xv), tv))
        if t is not None and t.defined and math.isinf(t.E) and math.isnan(m):
            tally.nan_at_inf += 1
            findings.append(Finding("nan_at_inf", sig.op, sig.name, rule, c, (m, v), tv))
        if t is None or not (fe and fv) or not (_finite(m) and _finite(v)):
            continue
        tally.computed += 1
        scale = t.scale
        if not scale > 0:
            scale = 1e-300
        tally.add_err("e", abs(m - t.E) / scale)
        if H.resolved(c):
            sd, sd_ref = math.sqrt(max(v, 0.0)), math.sqrt(max(t.Var, 0.0))
            tally.add_err("s", abs(sd - sd_ref) / max(sd_ref, SD_FLOOR * scale, 1e-300))
        # the range over the window is taken at the quadrature nodes (it can miss a sliver of
        # a jump's side): 1% of the width, plus rounding, is allowed
        width = t.hi - t.lo
        tol = 0.01 * width + 1e-9 * (abs(t.lo) + abs(t.hi)) + 1e-300
        span = width + 2.0 * tol
        if not (t.lo - tol <= m <= t.hi + tol) or v > 0.25 * span * span:  # (x * x: inf, no raise)
            tally.range_bad += 1


# ---- running a set of signatures ------------------------------------------------------------------
@dataclass
class SigResult:
    sig: H.Sig
    rules: list[str]
    cases: list[dict]
    truths: list
    interp: dict  # rule -> (2, n)
    const: dict  # rule -> (3, n): mean, var, and a row that is NaN where not applicable
    dag: Dag | None  # the merged run-time DAG (for C)
    errors: dict  # rule -> lowering error message
    plain: np.ndarray | None = None  # the unsmoothed program at the means, (n,)


def const_groups(cases: list[dict]) -> dict[tuple, list[int]]:
    """Points without correlation, grouped by their (sx, sy, sz)."""
    out: dict[tuple, list[int]] = {}
    for i, c in enumerate(cases):
        if c["yc"] == 0.0:
            out.setdefault((c["xs"], c["ys"], c["zs"]), []).append(i)
    return out


def run_sig(sig: H.Sig, cache: TruthCache, rules: list[str] | None = None,
            with_const: bool = True, cases: list[dict] | None = None) -> SigResult:
    rules = rules or rules_of(sig)
    cases = cases if cases is not None else sig.cases
    truths = [cache.get(sig, c) for c in cases]
    inputs = runtime_inputs(cases)
    sample = sample_points(cases)
    dags, used, errors = [], [], {}
    for r in rules:
        try:
            dags.append(lower_sig(sig, r, sample=sample))
            used.append(r)
        except (CompileError, Exception) as exc:  # noqa: BLE001 - recorded as a finding
            errors[r] = f"{type(exc).__name__}: {exc}".splitlines()[0]
    interp = {}
    merged = None
    if dags:
        merged = merge(dags)
        out = evaluate(merged, inputs)
        for k, r in enumerate(used):
            interp[r] = out[2 * k: 2 * k + 2]
    const = {}
    if with_const:
        groups = const_groups(cases)
        for r in used:
            arr = np.full((3, len(cases)), np.nan)
            for (sx, sy, sz), idx in groups.items():
                sig_map = {"X": sx, "Y": sy, "Z": sz}
                sub = [cases[i] for i in idx]
                pts = {"X": np.array([c["xm"] for c in sub]), "Y": np.array([c["ym"] for c in sub]),
                       "Z": np.array([c["zm"] for c in sub]), "u": np.array([c["u"] for c in sub]),
                       "w": np.array([c["w"] for c in sub])}
                try:
                    dag = lower_sig(sig, r, sigmas=sig_map, sample=pts)
                except (CompileError, Exception) as exc:  # noqa: BLE001
                    errors.setdefault(r, f"const form: {type(exc).__name__}: {exc}".splitlines()[0])
                    continue
                o = evaluate(dag, pts)
                arr[0, idx], arr[1, idx], arr[2, idx] = o[0], o[1], 0.0
            const[r] = arr
    plain = evaluate(program_dag(sig.program()), inputs)[0]
    return SigResult(sig, used, cases, truths, interp, const, merged, errors, plain)


def tally_sig(res: SigResult, c_outs: np.ndarray | None, tallies: dict, findings: list) -> None:
    op = res.sig.op
    for r, msg in res.errors.items():
        t = tallies.setdefault((op, r), Tally())
        t.lower_error = msg
        findings.append(Finding("lower_error", op, res.sig.name, r, {}, (msg,), None))
    for k, r in enumerate(res.rules):
        t = tallies.setdefault((op, r), Tally())
        c_part = None if c_outs is None else c_outs[2 * k: 2 * k + 2]
        classify(res.sig, r, res.cases, res.truths, res.interp[r], c_part, res.const.get(r),
                 t, findings, res.plain)


# ---- C in batches ----------------------------------------------------------------------------------
def c_batches(results: list[SigResult], max_nodes: int = 60000) -> list[list[SigResult]]:
    """Group signatures into translation units of at most ~max_nodes DAG nodes each."""
    batches, cur, size = [], [], 0
    for r in results:
        if r.dag is None:
            continue
        n = len(r.dag.nodes)
        if cur and size + n > max_nodes:
            batches.append(cur)
            cur, size = [], 0
        cur.append(r)
        size += n
    if cur:
        batches.append(cur)
    return batches


def run_c_batch(batch: list[SigResult]) -> list[np.ndarray]:
    return run_c([r.dag for r in batch], [runtime_inputs(r.cases) for r in batch])
