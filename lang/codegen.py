"""codegen: the structure of the code a C-family backend generates for a DAG (plain or smoothed).

Both backends (shd_backend_c, shd_backend_glsl) emit a variant the same way; only the text
of a type, a literal, an op, a declaration and a table differs, and each backend's emitter
subclasses `Emitter` with its dialect. The structure:
- nodes that depend only on constants and uniforms are computed once (before C's point
  loop); the rest per point;
- a select whose sides hold enough work gets lazy if/else branches, keyed by its condition,
  so selects on one condition share them (`branch_paths`);
- a Monte-Carlo group is a loop over its samples, its body emitted like a program (nested
  groups included), its draws from the group's sample pattern decorrelated per point by one
  32-bit hash (`pattern_draws`: the same numbers as shd_lang.patterns.draws);
- names come from topological indices, so equal DAGs give equal text.
"""
from __future__ import annotations

import hashlib

from . import patterns
from .binding import Layout
from .dag import Dag, Node, NodeId
from .ops import OPS

LAZY_MIN_COST = 8  # a select gets if/else branches only when its sides hold this much work


class Emitter:
    """The structure of a generated function; a backend's subclass gives its dialect (the
    methods that raise NotImplementedError, and REAL, INT, UINT: its float, index and 32-bit
    unsigned types)."""

    REAL = INT = UINT = ""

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
            return self.literal(node.value)
        return f"n{self.index[nid]}"

    # ---- the dialect --------------------------------------------------------------------
    def literal(self, x: float) -> str:
        raise NotImplementedError

    def decl(self, type_: str, v: str, expr: str) -> str:
        """The declaration of a value of `type_` that is set once."""
        raise NotImplementedError

    def let(self, v: str, expr: str) -> str:
        return self.decl(self.REAL, v, expr)

    def cast(self, type_: str, expr: str) -> str:
        raise NotImplementedError

    def finite(self, expr: str) -> str:
        raise NotImplementedError

    def hex32(self, value: int) -> str:
        raise NotImplementedError

    def expr(self, node: Node, args: list[str]) -> str:
        raise NotImplementedError

    def input_expr(self, node: Node) -> str:
        """An input lane's value at the current point: the point index, a varying lane or
        a uniform one."""
        raise NotImplementedError

    def body_emitter(self, body: Dag, group: str) -> "Emitter":
        """The emitter of a Monte-Carlo group's body (this dialect's)."""
        raise NotImplementedError

    def line_mark(self, file: str, line: int) -> str:
        """What maps the statements that follow back to a .shd line."""
        raise NotImplementedError

    def random_draws(self, node: Node, point: str, random: list[int]) -> dict[int, str]:
        """The `random` pattern's normals (64-bit counter hashes, lang/rng.py), per input."""
        raise NotImplementedError

    def table_text(self, name: str, flat) -> str:
        """The declaration of a file-scope constant table `name` of the values `flat`."""
        raise NotImplementedError

    # ---- the structure ------------------------------------------------------------------
    def line_directive(self, nid: NodeId, spans, section: list) -> list[str]:
        span = spans.get(nid)
        if span is None:
            return []
        key = (span.file, span.line)
        if self.last_line.get(id(section)) == key:
            return []
        self.last_line[id(section)] = key
        return [self.line_mark(span.file, span.line)]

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
            out += [indent + ln for ln in lines]
            if nid not in self._declared:  # else it is declared at the top of the body
                out.append(f"{indent}{self.REAL} {v};")
            out.append(f"{indent}if ({c} != 0.0) {{")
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
        body[:0] = [self.REAL + " " + ", ".join(self.name(x) for x in declared[k:k + 16]) + ";"
                    for k in range(0, len(declared), 16)]  # one splice: inserts were quadratic
        return hoisted, body

    def statement(self, nid: NodeId, node: Node) -> list[str]:
        v = self.name(nid)
        if node.op == "input":
            return [self.let(v, self.input_expr(node))]
        row = OPS[node.op]
        if row.group:
            return self.mc_block(nid, node)
        if row.moment:
            g = self.name(node.args[0])
            return [self.let(v, f"{g}_{row.moment}{node.attrs[0]}")]
        args = [self.name(a) for a in node.args]
        if nid in self._declared:
            return [f"{v} = {self.expr(node, args)};"]
        return [self.let(v, self.expr(node, args))]

    def mc_block(self, nid: NodeId, node: Node) -> list[str]:
        key, samples, seed, flags, pattern = node.attrs
        body = self.dag.regions[key]
        g = self.name(nid)
        point = self.name(node.args[-1])
        real = self.REAL
        lines = []
        for k in range(len(body.outputs)):  # sums about the first sample c (shd_lang.interp.mc_moments)
            lines.append(f"{real} {g}_sum{k} = 0.0, {g}_sq{k} = 0.0, {g}_c{k} = 0.0;")
        random = [j for j, flag in enumerate(flags) if flag == "r"]
        z = self.pattern_draws(g, node, point, random, lines)
        sampled = []
        k = 0
        for j, flag in enumerate(flags):
            mean = self.name(node.args[k])
            if flag == "r":
                sd = f"{g}_sd{j}"
                lines.append(self.let(sd, f"sqrt(shd_max({self.name(node.args[k + 1])}, 0.0))"))
                sampled.append("  " + self.let(f"{g}_in{j}", f"{mean} + {sd} * {z[j]}"))
                k += 2
            else:
                lines.append(self.let(f"{g}_in{j}", mean))
                k += 1
        inner = self.body_emitter(body, g)
        once, per_sample = inner.point_code()  # what only deterministic inputs feed: once
        lines += once
        lines.append(f"for ({self.INT} s = 0; s < {samples}; ++s) {{")
        if pattern != "random" and random:
            lines.append("  " + self.decl(self.INT, f"{g}_z", f"{g}_t + s * {len(random)}"))
        lines += sampled
        lines += ["  " + ln for ln in per_sample]
        for k, o in enumerate(body.outputs):
            val = inner.name(o)
            lines.append(f"  if (s == 0) {g}_c{k} = {self.finite(val)} ? {val} : 0.0;")
            lines.append(f"  {{ {real} d = {val} - {g}_c{k}; {g}_sum{k} += d; {g}_sq{k} += d * d; }}")
        lines.append("}")
        for k in range(len(body.outputs)):
            lines.append(self.let(f"{g}_md{k}", f"{g}_sum{k} / {samples}.0"))
            lines.append(self.let(f"{g}_mean{k}", f"{g}_c{k} + {g}_md{k}"))
            lines.append(self.let(f"{g}_var{k}", f"shd_mc_var({g}_sq{k} / {samples}.0 - "
                                                 f"{g}_md{k} * {g}_md{k}, {g}_mean{k})"))
        return lines

    def pattern_draws(self, g: str, node: Node, point: str, random: list[int],
                      lines: list[str]) -> dict[int, str]:
        """The standard normal of each random input j at sample s, as an expression; the
        per-point decorrelation (one 32-bit hash, table loads) goes into `lines`, before
        the sample loop; the loop sets `G_z`, the sample's row of the table. The same
        numbers as shd_lang.patterns.draws."""
        key, samples, seed, _, pattern = node.attrs
        if pattern == "random":
            return self.random_draws(node, point, random)
        if not random:
            return {}
        lanes = len(random)
        stream, tseed = patterns.group_streams(key, seed)
        table = patterns.table(pattern, samples, lanes, tseed)
        name = self.table(table)
        u, i = self.UINT, self.INT
        lines.append(self.decl(u, f"{g}_h", f"shd_mix32({self.cast(u, self.cast(i, point))} ^ "
                                             f"{self.hex32(stream)})"))
        copy = self.cast(i, f"{g}_h & {self.hex32(table.shape[0] - 1)}")
        lines.append(self.decl(i, f"{g}_t", f"{copy} * {samples * lanes}"))
        if lanes >= 2:
            rot = self.table(patterns.rotations(tseed))
            angle = self.cast(i, f"({g}_h >> {self.hex32(5)}) & {self.hex32(patterns.ROTATIONS - 1)}")
            lines.append(self.decl(i, f"{g}_r", f"{angle} * 2"))
            lines.append(self.let(f"{g}_cos", f"{rot}[{g}_r]"))
            lines.append(self.let(f"{g}_sin", f"{rot}[{g}_r + 1]"))
        if lanes % 2:
            lines.append(self.let(f"{g}_sign", f"({g}_h & {self.hex32(16)}) != {self.hex32(0)} ? -1.0 : 1.0"))
        z = {}
        for m in range(0, lanes - 1, 2):
            a, b = f"{name}[{g}_z + {m}]", f"{name}[{g}_z + {m + 1}]"
            z[random[m]] = f"({g}_cos * {a} - {g}_sin * {b})"
            z[random[m + 1]] = f"({g}_sin * {a} + {g}_cos * {b})"
        if lanes % 2:
            z[random[-1]] = f"({g}_sign * {name}[{g}_z + {lanes - 1}])"
        return z

    def table(self, values) -> str:
        """A file-scope constant table of `values`, named by its content (groups with the
        same pattern share one), declared once in self.tables."""
        flat = values.ravel()
        name = "shd_pattern_" + hashlib.blake2b(flat.tobytes(), digest_size=8).hexdigest()
        if name not in self.tables:
            self.tables[name] = self.table_text(name, flat)
        return name


class BodyEmitter:
    """What makes an emitter emit a Monte-Carlo group's body (mixed into each dialect's
    emitter): the statements of one sample, emitted like a program's point loop (lazy
    branches included), so a sample costs what one run of the plain program costs. Inputs
    read the group's `G_inJ`; nodes fed only by deterministic inputs are computed once per
    point, before the sample loop."""

    def __init__(self, body: Dag, group: str, lazy: bool, tables: dict[str, str]):
        super().__init__(body, Layout((), (), len(body.outputs)), lazy)
        self.group = group
        self.tables = tables  # the program's: the body emits none, but shares the one dict

    def name(self, nid: NodeId) -> str:
        node = self.dag.nodes[nid]
        if node.op == "const":
            return self.literal(node.value)
        return f"{self.group}_b{self.index[nid]}"

    def varying_nodes(self) -> set[NodeId]:
        out = set()
        for nid, node in self.dag.nodes.items():
            if (node.op == "input" and node.attrs[0] == "#in") or any(a in out for a in node.args):
                out.add(nid)
        return out

    def input_expr(self, node: Node) -> str:
        return f"{self.group}_in{node.attrs[1]}"


