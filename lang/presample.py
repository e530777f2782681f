"""Presampling: sampled smoothing, between supersampling and smoothing.

The footprint's variance is split, sigma^2 = sigma_s^2 + sigma_a^2, with sigma_s^2 = share *
sigma^2. The program is smoothed at sigma_a (any schedule of rules), and that smoothed
program is averaged over n pattern samples of the random inputs at sigma_s: a Gaussian of
variance sigma^2 is the convolution of the two, so the result estimates the same
band-limited value. n = 1 at share 0 is plain smoothing; share 1 is supersampling. In
between, the rules work on a narrower kernel, where their O(sigma^2) error is smaller, and
the samples average what the rules could not model.

The smoothed program becomes the body of one outer Monte-Carlo group (lang/rules/mc.py): its
random inputs are drawn from the pattern at sigma_s around the pixel, everything else is
the body, including Monte-Carlo groups of the schedule's own (nested groups: the
interpreter and the C backend run a group's body as a program). Variance lanes, when the
smoothed program has them: mean over the samples of the smoothed variance plus the variance
of the smoothed means (the law of total variance).
"""
from __future__ import annotations

import math
from typing import Mapping

from .dag import Dag, DagBuilder, Node, NodeId
from .diagnostics import InternalError
from .rules.mc import build_region

def split_sigmas(sigmas: Mapping[str, tuple[float, ...]], share: float
                 ) -> tuple[dict[str, tuple[float, ...]], dict[str, tuple[float, ...]]]:
    """(the smoothing's sigmas, the samples' sigmas): variances share and 1 - share of each."""
    if not 0.0 < share < 1.0:
        raise InternalError(f"a presampling share is in (0, 1), got {share}")
    inner = {k: tuple(s * math.sqrt(1.0 - share) for s in v) for k, v in sigmas.items()}
    outer = {k: tuple(s * math.sqrt(share) for s in v) for k, v in sigmas.items()}
    return inner, outer


def presampled(dag: Dag, sigmas: Mapping[str, tuple[float, ...]], n: int, seed: int,
               pattern: str, means: int) -> Dag:
    """`dag` (a smoothed program: `means` mean lanes, then as many variance lanes or none)
    averaged over n samples of its random inputs at `sigmas` (see the module doc)."""
    if n < 1:
        raise InternalError(f"presampling takes n >= 1 samples, got {n}")
    b = DagBuilder()
    variance: dict[NodeId, float] = {}  # of each random input's samples
    for nid, node in dag.nodes.items():
        if node.op == "input":
            b.add(node, dag.spans.get(nid))
            name, lane = node.attrs
            lanes = sigmas.get(name, ())
            if lane < len(lanes) and lanes[lane] > 0.0:
                variance[nid] = lanes[lane] ** 2
    members = [nid for nid, node in dag.nodes.items() if node.op not in ("input", "const")]
    inside = set(members)
    needed = list(dict.fromkeys(o for o in dag.outputs if o in inside))
    body, externals, flags, key = build_region(dag, members, needed, set(variance))
    args = []
    for a, flag in zip(externals, flags):
        args.append(a)
        if flag == "r":
            args.append(b.const(variance[a]))
    args.append(b.input("#point", 0))
    group = b.add(Node("mc", tuple(args), "g", (key, n, seed, flags, pattern)))
    at = {o: k for k, o in enumerate(needed)}

    def moment(o: NodeId, which: str) -> NodeId:
        """The sample mean (or variance) of output o; an output outside the body is a
        constant or an input: its mean is itself, its variance over the samples 0 or s^2."""
        if o in at:
            return b.add(Node("mc_" + which, (group,), "f", (at[o],)))
        if which == "mean":
            return b.add(dag.nodes[o])
        return b.const(variance.get(o, 0.0))

    outs = [moment(o, "mean") for o in dag.outputs[:means]]
    for o_mean, o_var in zip(dag.outputs[:means], dag.outputs[means:]):
        outs.append(b.apply("add", [moment(o_var, "mean"), moment(o_mean, "var")]))
    return b.finish(dag.inputs, outs, dag.out_type, dag.entry, dag.sources,
                    {key: body, **dag.regions})
