"""emit: a DAG (plain or smoothed) → one deterministic C translation unit.

The entry point, the same for every program:

    int shd_eval(int64_t n, const double *varying, const double *uniform, double *out,
                 int64_t point0, int threads);

`varying` holds n values per varying input lane (lane-major: lane k's values at
varying[k*n .. k*n+n-1]), `uniform` one value per uniform lane, and `out` receives n values
per output lane, lane-major. Point i has index point0 + i (the Monte-Carlo streams are keyed
by it). Nodes that depend only on constants and uniforms are computed once, before the
point loop; the loop runs on `threads` OpenMP threads. Monte-Carlo groups are sample loops.
Names come from topological indices, so equal DAGs give equal text; `#line` directives map
statements back to .shd lines.
"""
from __future__ import annotations

import hashlib
import math

from shd_lang import patterns
from shd_lang.binding import Layout
from shd_lang.dag import Dag, Node, NodeId
from shd_lang.ops import OPS
from shd_lang.rng import stream_key

ENTRY = "shd_eval"
LAZY_MIN_COST = 8  # a select gets if/else branches only when its sides hold this much work
ABI_VERSION = 1


def literal(x: float) -> str:
    if math.isnan(x):
        return "NAN"
    if math.isinf(x):
        return "INFINITY" if x > 0 else "(-INFINITY)"
    return x.hex()


class _Emitter:
    def __init__(self, dag: Dag, layout: Layout, lazy: bool = True):
        self.dag, self.layout, self.lazy = dag, layout, lazy
        self.index = {nid: i for i, nid in enumerate(dag.nodes)}
        self.var_slot = {key: k for k, key in enumerate(layout.varying)}
        self.uni_slot = {key: k for k, key in enumerate(layout.uniform)}
        self.last_line: dict[int, tuple] = {}  # per output section
        self.tables: dict[str, str] = {}  # sample patterns' constant tables, by name

    def name(self, nid: NodeId) -> str:
        node = self.dag.nodes[nid]
        if node.op == "const":
            return literal(node.value)
        return f"n{self.index[nid]}"

    def line_directive(self, nid: NodeId, spans, section: list) -> list[str]:
        span = spans.get(nid)
        if span is None:
            return []
        key = (span.file, span.line)
        if self.last_line.get(id(section)) == key:
            return []
        self.last_line[id(section)] = key
        return [f'#line {span.line} "{_c_string(span.file)}"']

    def expr(self, node: Node, args: list[str]) -> str:
        return OPS[node.op].c.format(*args)

    def varying_nodes(self) -> set[NodeId]:
        out = set()
        for nid, node in self.dag.nodes.items():
            if node.op == "input" and (node.attrs in self.var_slot or node.attrs[0] == "#point"):
                out.add(nid)
            elif OPS[node.op].sampling or any(a in out for a in node.args):
                out.add(nid)
        return out

    def branch_paths(self, moving: set[NodeId]) -> dict[NodeId, tuple]:
        """For each per-point node, the nest of branches it is only needed in: a tuple of
        (condition id, 1 or 2) from the outermost branch in, () if needed outside.

        A branch is keyed by its select's *condition*, not by the select: the selects that
        test the same condition share their branches. A rule that returns a mean and a
        variance as two selects on the same regime test (every piecewise rule does) then
        computes what the two sides share once, inside the branch, instead of outside both."""
        dag = self.dag
        uses: dict[NodeId, list[tuple[NodeId, int]]] = {}
        for nid, node in dag.nodes.items():
            if nid in moving:
                for k, a in enumerate(node.args):
                    uses.setdefault(a, []).append((nid, k))
        outputs = set(dag.outputs)
        paths: dict[NodeId, tuple] = {}
        for nid in reversed(list(dag.nodes)):
            if nid not in moving:
                continue
            if nid in outputs or dag.nodes[nid].op == "input" or OPS[dag.nodes[nid].op].sampling:
                paths[nid] = ()
                continue
            common = None
            for user, k in uses.get(nid, ()):
                unode = dag.nodes[user]
                here = paths[user]
                if unode.op == "select" and k in (1, 2) and unode.args[1] != unode.args[2]:
                    here = here + ((unode.args[0], k),)
                if common is None:
                    common = here
                else:
                    n = 0
                    while n < min(len(common), len(here)) and common[n] == here[n]:
                        n += 1
                    common = common[:n]
                if not common:
                    break
            paths[nid] = common or ()
        return paths

    def emit_level(self, path: tuple, limit: int, members: dict[tuple, list], out: list[str],
                   indent: str) -> None:
        """Emit the nodes of one branch nest that come before `limit` (a topological index)
        and are not emitted yet. A branch shared by several selects is emitted piecemeal:
        each select's if-block computes the branch's nodes that precede it, so everything a
        node needs is computed before it, in this block or in an earlier block of the same
        branch (which ran, since it tests the same conditions)."""
        dag = self.dag
        todo = members.get(path, ())
        k = self._cursor.get(path, 0)
        while k < len(todo) and self.index[todo[k]] < limit:
            nid = todo[k]
            k += 1
            self._cursor[path] = k
            node = dag.nodes[nid]
            lines = self.line_directive(nid, dag.spans, self._body_section)
            if node.op != "select" or node.args[1] == node.args[2]:
                out += [indent + ln for ln in lines + self.statement(nid, node)]
                continue
            c, a, b = (self.name(x) for x in node.args)
            then_p, else_p = path + ((node.args[0], 1),), path + ((node.args[0], 2),)
            v = self.name(nid)
            here = self.index[nid]
            lazy = (self._cost.get(then_p, 0) + self._cost.get(else_p, 0)) >= LAZY_MIN_COST
            if not lazy:
                # too little work to be worth a branch: compute both sides, as a ternary
                self.emit_level(then_p, here, members, out, indent)
                self.emit_level(else_p, here, members, out, indent)
                out += [indent + ln for ln in lines + self.statement(nid, node)]
                continue
            decl = "" if nid in self._declared else "double "
            out += [indent + ln for ln in lines] + [f"{indent}{decl}{v};", f"{indent}if ({c} != 0.0) {{"]
            self.emit_level(then_p, here, members, out, indent + "  ")
            out += [f"{indent}  {v} = {a};", f"{indent}}} else {{"]
            self.emit_level(else_p, here, members, out, indent + "  ")
            out += [f"{indent}  {v} = {b};", f"{indent}}}"]
            self.last_line[id(self._body_section)] = None

    def point_code(self) -> tuple[list[str], list[str]]:
        """(the statements computed once, before the loop; the loop body's statements): the
        nodes that vary go in the body, with lazy branches where a select's sides hold
        enough work."""
        dag = self.dag
        moving = self.varying_nodes()
        hoisted, body = [], []
        self._body_section = body
        paths = self.branch_paths(moving) if self.lazy else {nid: () for nid in moving}
        # nodes inside branches are declared at the top of the loop body: a branch shared by
        # several selects is split over their if-blocks, and a later block reads what an
        # earlier one computed
        self._declared = {nid for nid in moving if paths[nid]}
        self._cursor: dict[tuple, int] = {}
        members: dict[tuple, list] = {}
        self._cost: dict[tuple, int] = {}  # work inside each branch, nested branches included
        for nid, node in dag.nodes.items():
            if node.op == "const":
                continue
            if nid in moving:
                members.setdefault(paths[nid], []).append(nid)
                cost = OPS[node.op].cost
                for k in range(1, len(paths[nid]) + 1):
                    self._cost[paths[nid][:k]] = self._cost.get(paths[nid][:k], 0) + cost
                continue
            hoisted += self.line_directive(nid, dag.spans, hoisted)
            hoisted += self.statement(nid, node)
        self.emit_level((), len(self.index), members, body, "")
        declared = sorted(self._declared, key=self.index.__getitem__)
        body[:0] = ["double " + ", ".join(self.name(x) for x in declared[k:k + 16]) + ";"
                    for k in range(0, len(declared), 16)]  # one splice: inserts were quadratic
        return hoisted, body

    def emit(self) -> str:
        dag = self.dag
        hoisted, body = self.point_code()
        out_lines = [f"    out[(int64_t){k} * n + i] = {self.name(o)};"
                     for k, o in enumerate(dag.outputs)]
        lines = [
            "/* Generated by shd from " + _c_comment(_source_name(dag)) + ": do not edit. */",
            '#include "prelude.h"',
            "",
            f"SHD_EXPORT int shd_abi_version(void) {{ return {ABI_VERSION}; }}",
            f"SHD_EXPORT int shd_n_varying(void) {{ return {len(self.layout.varying)}; }}",
            f"SHD_EXPORT int shd_n_uniform(void) {{ return {len(self.layout.uniform)}; }}",
            f"SHD_EXPORT int shd_n_outputs(void) {{ return {len(dag.outputs)}; }}",
            "",
            f"SHD_EXPORT int {ENTRY}(int64_t n, const double *restrict varying, "
            "const double *restrict uniform, double *restrict out, int64_t point0, "
            "int threads) {",
            "  (void)varying; (void)uniform; (void)point0;",
        ]
        lines[-3:-3] = [t + "\n" for t in self.tables.values()]  # before the entry point
        lines += ["  " + h for h in hoisted]
        lines += [
            # chunks of 256 points handed out as threads finish theirs: static halves made a
            # 2-thread frame as slow as 1 thread whenever another process held a core
            # (results/threads/); 256 doubles per output lane keep threads off shared lines
            "  #pragma omp parallel for num_threads(threads > 0 ? threads : 1) "
            "schedule(dynamic, 256)",
            "  for (int64_t i = 0; i < n; ++i) {",
        ]
        lines += ["    " + b for b in body]
        lines += ["  " + o for o in out_lines]
        lines += ["  }", "  return 0;", "}", ""]
        return "\n".join(_fix_line_directives(lines))

    def statement(self, nid: NodeId, node: Node) -> list[str]:
        v = self.name(nid)
        if node.op == "input":
            name, lane = node.attrs
            if name == "#point":
                return [f"const double {v} = (double)(point0 + i);"]
            if node.attrs in self.var_slot:
                return [f"const double {v} = varying[(int64_t){self.var_slot[node.attrs]} * n + i];"]
            return [f"const double {v} = uniform[{self.uni_slot[node.attrs]}];"]
        row = OPS[node.op]
        if row.group:
            return self.mc_block(nid, node)
        if row.moment:
            g = self.name(node.args[0])
            return [f"const double {v} = {g}_{row.moment}{node.attrs[0]};"]
        args = [self.name(a) for a in node.args]
        if nid in self._declared:
            return [f"{v} = {self.expr(node, args)};"]
        return [f"const double {v} = {self.expr(node, args)};"]

    def mc_block(self, nid: NodeId, node: Node) -> list[str]:
        key, samples, seed, flags, pattern = node.attrs
        body = self.dag.regions[key]
        g = self.name(nid)
        point = self.name(node.args[-1])
        lines = []
        for k in range(len(body.outputs)):  # sums about the first sample c (shd_lang.interp.mc_moments)
            lines.append(f"double {g}_sum{k} = 0.0, {g}_sq{k} = 0.0, {g}_c{k} = 0.0;")
        random = [j for j, flag in enumerate(flags) if flag == "r"]
        z = self.pattern_draws(g, node, point, random, lines)
        sampled = []
        k = 0
        for j, flag in enumerate(flags):
            mean = self.name(node.args[k])
            if flag == "r":
                sd = f"{g}_sd{j}"
                lines.append(f"const double {sd} = sqrt(shd_max({self.name(node.args[k + 1])}, 0.0));")
                sampled.append(f"  const double {g}_in{j} = {mean} + {sd} * {z[j]};")
                k += 2
            else:
                lines.append(f"const double {g}_in{j} = {mean};")
                k += 1
        inner = _BodyEmitter(body, g, self.lazy, self.tables)
        once, per_sample = inner.point_code()  # what only deterministic inputs feed: once
        lines += once
        lines.append(f"for (int64_t s = 0; s < {samples}; ++s) {{")
        if pattern != "random" and random:
            lines.append(f"  const double *{g}_z = {g}_t + s * {len(random)};")
        lines += sampled
        lines += ["  " + ln for ln in per_sample]
        for k, o in enumerate(body.outputs):
            val = inner.name(o)
            lines.append(f"  if (s == 0) {g}_c{k} = isfinite({val}) ? {val} : 0.0;")
            lines.append(f"  {{ const double d = {val} - {g}_c{k}; {g}_sum{k} += d; {g}_sq{k} += d * d; }}")
        lines.append("}")
        for k in range(len(body.outputs)):
            lines.append(f"const double {g}_md{k} = {g}_sum{k} / {samples}.0;")
            lines.append(f"const double {g}_mean{k} = {g}_c{k} + {g}_md{k};")
            lines.append(f"const double {g}_var{k} = shd_mc_var({g}_sq{k} / {samples}.0 - "
                         f"{g}_md{k} * {g}_md{k}, {g}_mean{k});")
        return lines

    def pattern_draws(self, g: str, node: Node, point: str, random: list[int],
                      lines: list[str]) -> dict[int, str]:
        """The standard normal of each random input j at sample s, as a C expression; the
        per-point decorrelation (one hash, table loads) goes into `lines`, before the sample
        loop. The same numbers as shd_lang.patterns.draws."""
        key, samples, seed, _, pattern = node.attrs
        if pattern == "random":
            return {j: f"shd_normal(UINT64_C({stream_key(key, j, seed)}), (uint64_t){point}, "
                       f"(uint64_t)s, (uint64_t){samples})" for j in random}
        if not random:
            return {}
        lanes = len(random)
        stream, tseed = patterns.group_streams(key, seed)
        table = patterns.table(pattern, samples, lanes, tseed)
        name = self.table(table)
        lines.append(f"const uint64_t {g}_h = shd_mix64((uint64_t){point} ^ UINT64_C({stream}));")
        lines.append(f"const double *{g}_t = {name} + (int64_t)({g}_h & UINT64_C("
                     f"{table.shape[0] - 1})) * {samples * lanes};")
        if lanes >= 2:
            rot = self.table(patterns.rotations(tseed))
            lines.append(f"const double *{g}_r = {rot} + (int64_t)(({g}_h >> 5) & UINT64_C("
                         f"{patterns.ROTATIONS - 1})) * 2;")
            lines.append(f"const double {g}_cos = {g}_r[0], {g}_sin = {g}_r[1];")
        if lanes % 2:
            lines.append(f"const double {g}_sign = ({g}_h & UINT64_C(16)) ? -1.0 : 1.0;")
        z = {}
        for m in range(0, lanes - 1, 2):
            a, b = f"{g}_z[{m}]", f"{g}_z[{m + 1}]"
            z[random[m]] = f"({g}_cos * {a} - {g}_sin * {b})"
            z[random[m + 1]] = f"({g}_sin * {a} + {g}_cos * {b})"
        if lanes % 2:
            z[random[-1]] = f"({g}_sign * {g}_z[{lanes - 1}])"
        return z

    def table(self, values) -> str:
        """A file-scope constant table of `values`, named by its content (so units joined
        into one library share one copy)."""
        flat = values.ravel()
        name = "shd_pattern_" + hashlib.blake2b(flat.tobytes(), digest_size=8).hexdigest()
        if name not in self.tables:
            rows = [", ".join(literal(float(x)) for x in flat[k:k + 4])
                    for k in range(0, len(flat), 4)]
            self.tables[name] = "\n".join(
                [f"#ifndef {name.upper()}", f"#define {name.upper()}",
                 f"static const double {name}[{len(flat)}] = {{"]
                + ["  " + r + "," for r in rows] + ["};", "#endif"])
        return name


class _BodyEmitter(_Emitter):
    """A Monte-Carlo group's body as the statements of one sample, emitted like a program's
    point loop (lazy branches included), so a sample costs what one run of the plain program
    costs. Inputs read the group's `G_inJ`; nodes fed only by deterministic inputs are
    computed once per point, before the sample loop."""

    def __init__(self, body: Dag, group: str, lazy: bool, tables: dict[str, str]):
        super().__init__(body, Layout((), (), len(body.outputs)), lazy)
        self.group = group
        self.tables = tables  # the program's: the body emits none, but shares the one dict

    def name(self, nid: NodeId) -> str:
        node = self.dag.nodes[nid]
        if node.op == "const":
            return literal(node.value)
        return f"{self.group}_b{self.index[nid]}"

    def varying_nodes(self) -> set[NodeId]:
        out = set()
        for nid, node in self.dag.nodes.items():
            if (node.op == "input" and node.attrs[0] == "#in") or any(a in out for a in node.args):
                out.add(nid)
        return out

    def statement(self, nid: NodeId, node: Node) -> list[str]:
        if node.op == "input":
            return [f"const double {self.name(nid)} = {self.group}_in{node.attrs[1]};"]
        return super().statement(nid, node)


def _fix_line_directives(lines: list[str]) -> list[str]:
    """#line must start its line (no indentation is needed, but keep it readable)."""
    return [ln.strip() if ln.strip().startswith("#line") else ln for ln in lines]


def _source_name(dag: Dag) -> str:
    for span in dag.spans.values():
        return span.file
    return "<program>"


def _c_string(text: str) -> str:
    return text.replace("\\", "\\\\").replace('"', '\\"')


def _c_comment(text: str) -> str:
    return text.replace("*/", "* /")


def emit(dag: Dag, varying=None, lazy: bool = True) -> tuple[str, Layout]:
    """C source for `dag` and its input layout. `varying`: names of per-point inputs
    (default: all). `lazy`: compute what only one side of a select needs inside that side's
    branch (False: every node unconditionally, for comparison)."""
    layout = Layout.of(dag, [d.name for d in dag.inputs] if varying is None else varying)
    return emit_layout(dag, layout, lazy), layout


def emit_layout(dag: Dag, layout: Layout, lazy: bool = True) -> str:
    """C source for `dag` taking its inputs in `layout` (a Variant's)."""
    return _Emitter(dag, layout, lazy).emit()
