"""ranges: a static interval for every node of a DAG (interval arithmetic, lang/intervals.py).

Assumes: `dag` is topologically ordered. Guarantees: for every node, an interval holding every
real value the node can take for any inputs in `inputs` (by name; an input not named can be
anything), NaN aside. Each op's range comes from its row's `rng` column; an op without one is
unbounded. Beyond interval arithmetic, what normalize implies: x / sqrt(S), S a sum of squares
holding x*x, lies in [-1, 1] (a unit vector's component), and a sum of constant multiples of
one unit vector's distinct components, or a dot product of two unit vectors, is bounded by
Cauchy-Schwarz. The smoothing rules use it (lang/rules/lower.py): the true smoothed value of a node
is an average of its values, so it lies in the node's range, and its variance is at most
(hi - lo)^2 / 4.
"""
from __future__ import annotations

import math
from typing import Mapping

from .. import intervals as I
from ..dag import Dag, NodeId
from ..ops import OPS


def ranges(dag: Dag, inputs: Mapping[str, I.Interval] | None = None) -> dict[NodeId, I.Interval]:
    inputs = inputs or {}
    out: dict[NodeId, I.Interval] = {}
    vec = _Vectors(dag, out)
    for nid, node in dag.nodes.items():
        if node.op == "const":
            out[nid] = I.point(float(node.value))
            continue
        if node.op == "input":
            out[nid] = inputs.get(node.attrs[0], I.ALL)
            continue
        if node.op == "add" and (terms := _unrotated_squares(dag, nid)) is not None:
            r = I.point(0.0)  # a sum of squares, some of them rotated pairs: see below
            for t in terms:
                r = I.add(r, I.square(out[t]))
        else:
            r = arithmetic_range(node, out)
        out[nid] = _meet(r, vec.visit(nid, node))
    return out


def arithmetic_range(node, out: Mapping[NodeId, I.Interval]) -> I.Interval:
    """The node's interval from its arguments' intervals in `out` by its op's `rng` alone
    (x * x never negative): what the structure-aware bounds above may tighten."""
    if node.op == "mul" and node.args[0] == node.args[1]:
        return I.square(out[node.args[0]])
    rng = OPS[node.op].rng
    return I.ALL if rng is None else rng(*(out[a] for a in node.args))


# ---- vectors of bounded norm: what normalize, dot products and reflection imply ---------------
class _Vectors:
    """Scalar lanes that are components of a vector whose norm is bounded: comp[nid] = (key,
    lane, coef), the node's value being coef times lane `lane` of vector `key`, and
    norm[key] the bound on that vector's length. Sources: normalize (x / sqrt(S), S a sum of
    squares holding x*x: norm 1) and reflection (R = 2 m U - W with U a unit vector, W
    constant and m = U.W or max(U.W, 0): |R| <= |W|). Sums of constant multiples of one
    vector's distinct lanes, and dot products of two vectors, are then bounded by
    Cauchy-Schwarz."""

    def __init__(self, dag: Dag, out: dict):
        self.dag, self.out = dag, out
        # sqrt(sum of squares) -> (the squared nodes, the sum of its constant terms, the one
        # constant lane taken from them)
        self.squares: dict[NodeId, tuple] = {}
        self.comp: dict[NodeId, tuple] = {}
        self.norm: dict[object, float] = {}

    def visit(self, nid: NodeId, node) -> I.Interval | None:
        op, args = node.op, node.args
        if op == "sqrt":
            self._sum_of_squares(nid, args[0])
        elif op == "div" and args[1] in self.squares and self._lane_of(args[0], args[1]):
            self.comp[nid] = (args[1], args[0], 1.0)
            self.norm[args[1]] = 1.0
        elif op == "neg" and args[0] in self.comp:
            key, lane, coef = self.comp[args[0]]
            self.comp[nid] = (key, lane, -coef)
        elif op == "sub" and self._const(args[1]) is not None:
            self._reflection(nid, args[0], self._const(args[1]))
        if nid in self.comp:
            key, _, coef = self.comp[nid]
            b = abs(coef) * self.norm[key] * (1.0 + 1e-14)
            return (-b, b)
        if op in ("add", "sub"):
            return self._form_bound(nid)
        return None

    def _const(self, nid: NodeId) -> float | None:
        n = self.dag.nodes[nid]
        return float(n.value) if n.op == "const" else None

    def _lane_of(self, x: NodeId, norm: NodeId) -> bool:
        """Whether x / norm is a lane of a unit vector: x*x is one of the norm's squares, or x
        is a constant k with k^2 at most the norm's constant terms (a folded lane, as the
        y = -1 of the saddle's normal; one such lane per norm)."""
        squares, const_sum, used = self.squares[norm]
        if x in squares:
            return True
        k = self._const(x)
        if k is None or k * k > const_sum or (used is not None and used != x):
            return False
        self.squares[norm] = (squares, const_sum, x)
        return True

    def _sum_of_squares(self, nid: NodeId, arg: NodeId) -> None:
        terms: list = []
        _sum_leaves(self.dag, arg, 1.0, terms)
        squares, const_sum = [], 0.0
        for sign, t in terms:
            tn = self.dag.nodes[t]
            if sign > 0 and tn.op == "mul" and tn.args[0] == tn.args[1]:
                squares.append(tn.args[0])
            elif tn.op == "const" and sign * float(tn.value) >= 0.0:
                const_sum += sign * float(tn.value)
            elif not ((sign > 0 and self.out[t][0] >= 0.0) or (sign < 0 and self.out[t][1] <= 0.0)):
                return
        if squares or const_sum > 0.0:
            self.squares[nid] = (frozenset(squares), const_sum, None)

    def form(self, nid: NodeId):
        """A sum's terms: {key: {lane: coef}} (constant multiples of components), dot products
        {(key, key): [(lane, lane, coef)]}, and the interval of the rest."""
        terms: list = []
        _sum_leaves(self.dag, nid, 1.0, terms)
        lin: dict = {}
        dots: dict = {}
        rest = (0.0, 0.0)
        for sign, t in terms:
            tn = self.dag.nodes[t]
            if t in self.comp:
                key, lane, coef = self.comp[t]
                lin.setdefault(key, {}).setdefault(lane, 0.0)
                lin[key][lane] += sign * coef
                continue
            if tn.op == "mul":
                a, b = tn.args
                if a in self.comp and b in self.comp:
                    (ka, la, ca), (kb, lb, cb) = self.comp[a], self.comp[b]
                    dots.setdefault((ka, kb), []).append((la, lb, sign * ca * cb))
                    continue
                c, u = (a, b) if self._const(a) is not None else (b, a)
                if self._const(c) is not None and u in self.comp:
                    key, lane, coef = self.comp[u]
                    lin.setdefault(key, {}).setdefault(lane, 0.0)
                    lin[key][lane] += sign * coef * self._const(c)
                    continue
            rest = I.add(rest, self.out[t] if sign > 0 else I.neg(self.out[t]))
        return lin, dots, rest

    def _form_bound(self, nid: NodeId) -> I.Interval | None:
        lin, dots, rest = self.form(nid)
        if not lin and not dots:
            return None
        total = rest
        for key, coeffs in lin.items():
            r = math.sqrt(sum(c * c for c in coeffs.values())) * self.norm[key] * (1.0 + 1e-14)
            total = I.add(total, (-r, r))
        for (ka, kb), pairs in dots.items():
            la, lb = [p[0] for p in pairs], [p[1] for p in pairs]
            top = max(abs(p[2]) for p in pairs) * self.norm[ka] * self.norm[kb] * (1.0 + 1e-14)
            r = top if len(set(la)) == len(la) and len(set(lb)) == len(lb) else \
                sum(abs(p[2]) for p in pairs) * self.norm[ka] * self.norm[kb]
            total = I.add(total, (-r, r))
        return total

    def _reflection(self, nid: NodeId, scaled: NodeId, w: float) -> None:
        """nid = k * t - w with t a unit vector's lane (coefficient +-1), k = 2 m and m = d or
        max(d, 0), d = sum of w_l t_l over t's vector: a lane of R = 2 m t - W, |R| <= |W|."""
        sn = self.dag.nodes[scaled]
        if sn.op != "mul":
            return
        for k, t in (sn.args, sn.args[::-1]):
            if t not in self.comp or abs(self.comp[t][2]) != 1.0:
                continue
            key, lane, coef = self.comp[t]
            kn = self.dag.nodes[k]
            if self.norm[key] != 1.0 or kn.op != "mul":
                continue
            two, m = kn.args if self._const(kn.args[0]) == 2.0 else kn.args[::-1]
            if self._const(two) != 2.0:
                continue
            mn = self.dag.nodes[m]
            d = mn.args[0] if (mn.op in ("max", "hmax") and self._const(mn.args[1]) == 0.0) else m
            lin, dots, rest = self.form(d)
            if dots or rest != (0.0, 0.0) or set(lin) != {key}:
                continue
            if lin[key].get(lane) != w * coef:  # d's weight on t = W's lane
                continue
            rkey = ("reflect", k, key)
            self.comp[nid] = (rkey, lane, 1.0)
            self.norm[rkey] = math.sqrt(sum(c * c for c in lin[key].values()))
            return


# ---- a 2-D rotation keeps length: (p c - q s)^2 + (p s + q c)^2 = p^2 + q^2 ------------------
def _unrotated_squares(dag: Dag, nid: NodeId) -> list[NodeId] | None:
    """When `nid` is a sum of squares X1*X1 + X2*X2 + ... in which some pair (A, B) is
    ±(p cos(th) ∓ q sin(th)), ±(p sin(th) ± q cos(th)) for one th, the signs such that the
    cross terms cancel (a camera turning a ray, once or twice): the nodes whose squares sum to
    it with every such pair replaced by (p, q), repeatedly. Interval arithmetic alone cannot
    see that cos^2 + sin^2 = 1 and would bound the sum below by 0. None when nothing turns."""
    leaves: list = []
    _sum_leaves(dag, nid, 1.0, leaves)
    if len(leaves) < 2 or any(sign < 0 or dag.nodes[x].op != "mul"
                              or dag.nodes[x].args[0] != dag.nodes[x].args[1]
                              for sign, x in leaves):
        return None
    terms = [dag.nodes[x].args[0] for _, x in leaves]
    turned = False
    while True:
        pair = next(((i, j, pq) for i in range(len(terms)) for j in range(len(terms))
                     if i != j and (pq := _rotated_pair(dag, terms[i], terms[j]))), None)
        if pair is None:
            return terms if turned else None
        i, j, pq = pair
        terms = [t for k, t in enumerate(terms) if k not in (i, j)] + list(pq)
        turned = True


def _rotated_pair(dag: Dag, a: NodeId, b: NodeId) -> tuple[NodeId, NodeId] | None:
    """(p, q) when a = ±(p cos(th) + ε q sin(th)) and b = ±(p sin(th) + ε' q cos(th)) with the
    cross terms of a^2 + b^2 cancelling."""
    fa, fb = _trig_form(dag, a), _trig_form(dag, b)
    if fa is None or fb is None or fa[0] != fb[0]:
        return None
    (pa, sa), (qa, ta) = fa[1]["cos"], fa[1]["sin"]
    (qb, tb), (pb, sb) = fb[1]["cos"], fb[1]["sin"]
    if pa == pb and qa == qb and sa * ta == -(sb * tb):
        return pa, qa
    return None


def _trig_form(dag: Dag, nid: NodeId):
    """(th, {"cos": (coefficient, sign), "sin": (coefficient, sign)}) when the node is
    ±(u cos(th) ± v sin(th)), the products in either order; else None."""
    sign = 1.0
    node = dag.nodes[nid]
    while node.op == "neg":
        sign, node = -sign, dag.nodes[node.args[0]]
    if node.op not in ("add", "sub"):
        return None
    form, theta = {}, None
    for k, term in enumerate(node.args):
        t, tsign = dag.nodes[term], -1.0 if k == 1 and node.op == "sub" else 1.0
        while t.op == "neg":
            t, tsign = dag.nodes[t.args[0]], -tsign
        if t.op != "mul":
            return None
        trig = [i for i, a in enumerate(t.args) if dag.nodes[a].op in ("cos", "sin")]
        if not trig:
            return None
        i = trig[0]
        f = dag.nodes[t.args[i]]
        if theta not in (None, f.args[0]) or f.op in form:
            return None
        theta, coef = f.args[0], t.args[1 - i]
        while dag.nodes[coef].op == "neg":
            coef, tsign = dag.nodes[coef].args[0], -tsign
        form[f.op] = (coef, sign * tsign)
    return (theta, form) if len(form) == 2 else None


def _sum_leaves(dag: Dag, nid: NodeId, sign: float, out: list, depth: int = 0) -> None:
    """The signed terms of an add/sub/neg tree (a dot product as the builtins expand it)."""
    node = dag.nodes[nid]
    if depth < 16 and node.op in ("add", "sub"):
        _sum_leaves(dag, node.args[0], sign, out, depth + 1)
        _sum_leaves(dag, node.args[1], sign if node.op == "add" else -sign, out, depth + 1)
    elif depth < 16 and node.op == "neg":
        _sum_leaves(dag, node.args[0], -sign, out, depth + 1)
    else:
        out.append((sign, nid))


def _meet(a: I.Interval, b: I.Interval | None) -> I.Interval:
    if b is None:
        return a
    lo, hi = max(a[0], b[0]), min(a[1], b[1])
    return (lo, hi) if lo <= hi else a
