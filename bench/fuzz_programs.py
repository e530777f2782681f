"""fuzz_programs: a hypothesis strategy for whole shd programs, grammar-aware and mostly
well-typed, with deliberate misuse mixed in.

`programs()` draws a few helper functions and consts and an entry `main`: declarations (with
and without a value, const), assignments (plain, compound, to swizzles and components), if/else,
for loops (constant bounds, sometimes huge, negative or runtime), early returns and blocks;
expressions of every type (float, bool, int, vec2-4) with operators, vector constructors,
swizzles, indexing, ternaries, select(), every builtin and calls of the helpers. With a small
probability at each choice the generator breaks a rule on purpose: a wrong type, a builtin
with the wrong number of arguments, select() with a non-bool condition or mismatched sides, a
constructor with the wrong lane count, a bad swizzle, an out-of-range or runtime index, an
undefined name, recursion, a missing return. The checker must see a valid program or a
located error, whatever comes out.
"""
from __future__ import annotations

from hypothesis import strategies as st

VALUE_TYPES = ("float", "bool", "vec2", "vec3", "vec4")
ALL_TYPES = VALUE_TYPES + ("int",)
LANES = {"float": 1, "vec2": 2, "vec3": 3, "vec4": 4}
# builtin -> number of float-or-vector arguments
BUILTINS = {
    **{n: 1 for n in ("sin", "cos", "tan", "asin", "acos", "exp", "exp2", "log", "log2", "sqrt",
                      "inversesqrt", "abs", "sign", "floor", "ceil", "fract", "round", "trunc",
                      "radians", "degrees")},
    **{n: 2 for n in ("pow", "mod", "min", "max", "hmin", "hmax", "step", "atan")},
    **{n: 3 for n in ("clamp", "smoothstep", "mix")},
}
FLOATS = ("0.0", "1.0", "0.5", "-2.5", "3.0", "1e-3", "1e9", "1e999", "1e-999", "0.1", "7.25")
FINITE = tuple(f for f in FLOATS if f != "1e999")
SWIZZLE = "xyzw"


class _Gen:
    def __init__(self, draw, bad: float):
        self.draw = draw
        self.bad = bad  # probability of breaking a rule at each choice
        self.scopes: list[dict[str, str]] = []
        self.functions: dict[str, tuple[str, tuple[str, ...]]] = {}
        self.globals: dict[str, str] = {}  # consts, visible in every function
        self.fixed: set[str] = set()  # local consts and loop variables: not assigned to
        self.counter = 0

    # ---- choices ---------------------------------------------------------------------------
    def p(self, prob: float) -> bool:
        return self.draw(st.integers(0, 999)) < prob * 1000

    def one(self, options):
        return self.draw(st.sampled_from(list(options)))

    def int_in(self, lo: int, hi: int) -> int:
        return self.draw(st.integers(lo, hi))

    def fresh(self, stem: str = "v") -> str:
        self.counter += 1
        return f"{stem}{self.counter}"

    def vars_of(self, t: str) -> list[str]:
        return sorted({n for s in self.scopes for n, u in s.items() if u == t})

    # ---- expressions -----------------------------------------------------------------------
    def expr(self, t: str, depth: int) -> str:
        if t == "void" or self.p(self.bad / 2):
            t = self.one(ALL_TYPES)  # the wrong type, on purpose
        if depth <= 0 or self.p(0.25):
            return self.leaf(t)
        return {"float": self.float_expr, "bool": self.bool_expr, "int": self.int_expr}.get(
            t, self.vec_expr)(t, depth - 1)

    def leaf(self, t: str) -> str:
        names = self.vars_of(t)
        if names and self.p(0.6):
            return self.one(names)
        if self.p(self.bad / 4):
            return self.one(("undefined_name", "main", "sin", "float", "x_"))
        if t == "float":
            return self.one(FLOATS)
        if t == "bool":
            return self.one(("true", "false"))
        if t == "int":
            return str(self.one((0, 1, 2, 3, -1, 7, 100, 2147483647)))
        return f"{t}({self.one(FLOATS)})"

    def call(self, name: str, args: list[str]) -> str:
        if self.p(self.bad):  # the wrong number of arguments
            if args and self.p(0.5):
                args = args[:-1]
            else:
                args = args + [args[0] if args else "1.0"]
        return f"{name}({', '.join(args)})"

    def float_expr(self, t: str, d: int) -> str:
        form = self.int_in(0, 11)
        if form == 0:
            return f"({self.expr('float', d)} {self.one('+-*/')} {self.expr('float', d)})"
        if form == 1:
            return f"-({self.expr('float', d)})"
        if form == 2:
            name = self.one(sorted(BUILTINS))
            return self.call(name, [self.expr("float", d) for _ in range(BUILTINS[name])])
        if form == 3:
            v = self.one(("vec2", "vec3", "vec4"))
            return self.call(self.one(("dot", "distance")), [self.expr(v, d), self.expr(v, d)])
        if form == 4:
            return self.call("length", [self.expr(self.one(("vec2", "vec3", "vec4")), d)])
        if form == 5:
            v = self.one(("vec2", "vec3", "vec4"))
            k = LANES[v] if not self.p(self.bad) else 4
            return f"{self.expr(v, d)}.{self.one(SWIZZLE[:k])}"
        if form == 6:
            v = self.one(("vec2", "vec3", "vec4"))
            idx = self.int_in(0, LANES[v] - 1) if not self.p(self.bad) else self.one(
                ("-1", "4", "1.0", "99999999999999999999"))
            return f"{self.expr(v, d)}[{idx}]"
        if form == 7:
            return f"float({self.expr(self.one(('bool', 'int', 'float')), d)})"
        if form == 8:
            return self.choose("float", d)
        if form == 9:
            return self.user_call("float", d)
        if form == 10:
            return f"({self.expr('float', d)})"
        return self.expr("int", d)  # promoted

    def choose(self, t: str, d: int) -> str:
        cond = self.expr("bool", d) if not self.p(self.bad) else self.expr("float", d)
        a, b = self.expr(t, d), self.expr(t if not self.p(self.bad) else self.one(ALL_TYPES), d)
        if self.p(0.5):
            return f"({cond} ? {a} : {b})"
        return self.call("select", [cond, a, b])

    def bool_expr(self, t: str, d: int) -> str:
        form = self.int_in(0, 6)
        if form == 0:
            return f"({self.expr('float', d)} {self.one(('<', '<=', '>', '>='))} {self.expr('float', d)})"
        if form == 1:
            u = self.one(ALL_TYPES)
            return f"({self.expr(u, d)} {self.one(('==', '!='))} {self.expr(u, d)})"
        if form == 2:
            return f"({self.expr('bool', d)} {self.one(('&&', '||'))} {self.expr('bool', d)})"
        if form == 3:
            return f"!{self.expr('bool', d)}"
        if form == 4:
            return f"bool({self.expr('float', d)})"
        if form == 5:
            return self.choose("bool", d)
        return self.user_call("bool", d)

    def int_expr(self, t: str, d: int) -> str:
        form = self.int_in(0, 3)
        if form == 0:  # '/' may divide by zero: only when breaking rules
            ops = "+-*/" if self.p(self.bad) else "+-*"
            return f"({self.expr('int', d)} {self.one(ops)} {self.expr('int', d)})"
        if form == 1:
            return f"int({self.one(FLOATS if self.p(self.bad) else FINITE)})"
        if form == 2:
            return f"-({self.expr('int', d)})"
        return self.leaf("int")

    def vec_expr(self, t: str, d: int) -> str:
        n = LANES[t]
        form = self.int_in(0, 7)
        if form == 0:  # a constructor from parts that add up to n lanes (or not, on purpose)
            parts, left = [], n if not self.p(self.bad) else self.int_in(0, 6)
            while left > 0:
                k = self.int_in(1, min(left, 4))
                parts.append(self.expr("float" if k == 1 else f"vec{k}", d))
                left -= k
            return f"{t}({', '.join(parts)})"
        if form == 1:
            src = self.one(("vec2", "vec3", "vec4"))
            k = LANES[src] if not self.p(self.bad) else 4
            width = n if not self.p(self.bad) else self.int_in(1, 5)
            sw = "".join(self.one(SWIZZLE[:k]) for _ in range(width))
            return f"{self.expr(src, d)}.{sw}"
        if form == 2:
            right = t if self.p(0.7) else "float"
            return f"({self.expr(t, d)} {self.one('+-*/')} {self.expr(right, d)})"
        if form == 3:
            name = self.one(sorted(BUILTINS))
            return self.call(name, [self.expr(t, d) for _ in range(BUILTINS[name])])
        if form == 4:
            return self.call("normalize", [self.expr(t, d)])
        if form == 5 and t == "vec3":
            return self.call("cross", [self.expr("vec3", d), self.expr("vec3", d)])
        if form == 6:
            return self.user_call(t, d)
        return self.choose(t, d)

    def user_call(self, t: str, d: int) -> str:
        fns = [n for n, (ret, _) in self.functions.items() if ret == t]
        if not fns:
            return self.leaf(t)
        name = self.one(fns)
        return self.call(name, [self.expr(p, d) for p in self.functions[name][1]])

    # ---- statements ------------------------------------------------------------------------
    def block(self, ret: str, depth: int, n: int) -> list[str]:
        self.scopes.append({})
        out = [self.stmt(ret, depth) for _ in range(n)]
        self.scopes.pop()
        return out

    def stmt(self, ret: str, depth: int) -> str:
        form = self.int_in(0, 9) if depth > 0 else self.int_in(0, 3)
        if form <= 1:
            return self.declare()
        if form <= 3:
            return self.assign()
        if form <= 5:
            cond = self.expr("bool", 2) if not self.p(self.bad) else self.expr("float", 2)
            then = " ".join(self.block(ret, depth - 1, self.int_in(0, 3)))
            other = (" else { " + " ".join(self.block(ret, depth - 1, self.int_in(0, 2))) + " }"
                     if self.p(0.5) else "")
            return f"if ({cond}) {{ {then} }}{other}"
        if form <= 7:
            return self.loop(ret, depth)
        if form == 8:
            return f"return {self.expr(ret, 3)};"
        return "{ " + " ".join(self.block(ret, depth - 1, self.int_in(0, 3))) + " }"

    def declare(self) -> str:
        t = self.one(ALL_TYPES)
        name = self.fresh()
        if self.p(0.1):
            text = f"{t} {name};"  # assigned later, or read too early
        elif self.p(0.1):
            scopes, self.scopes = self.scopes, self.scopes[:1]  # consts see only consts
            text = f"const {t} {name} = {self.expr(t, 3)};"
            self.scopes = scopes
            self.fixed.add(name)
        else:
            text = f"{t} {name} = {self.expr(t, 3)};"
        self.scopes[-1][name] = t
        return text

    def assign(self) -> str:
        bad = self.p(self.bad)  # assign to a const or a loop variable, on purpose
        scopes = self.scopes if bad else self.scopes[1:]
        names = sorted({n for s in scopes for n in s if bad or n not in self.fixed})
        if self.p(self.bad / 4):
            return f"{self.fresh('undeclared')} = 1.0;"
        if not names:
            return self.declare()
        name = self.one(names)
        t = next(s[name] for s in reversed(self.scopes) if name in s)
        arith = t in LANES or self.p(self.bad)  # += and friends: numbers and vectors only
        op = self.one(("=", "=", "+=", "-=", "*=", "/=") if arith else ("=",))
        if t in LANES and t != "float" and self.p(0.4):
            if self.p(0.5):
                k = self.int_in(1, LANES[t])
                if self.p(self.bad):  # may repeat a component: not assignable
                    sw = "".join(self.one(SWIZZLE[:LANES[t]]) for _ in range(k))
                else:
                    sw = "".join(self.draw(st.permutations(SWIZZLE[:LANES[t]]))[:k])
                return f"{name}.{sw} {op} {self.expr('float' if k == 1 else f'vec{k}', 2)};"
            return f"{name}[{self.int_in(0, LANES[t] - 1)}] {op} {self.expr('float', 2)};"
        return f"{name} {op} {self.expr(t, 3)};"

    def loop(self, ret: str, depth: int) -> str:
        var = self.fresh("i")
        if self.p(self.bad):  # anything: huge, endless or runtime bounds
            start = self.one(("0", "1", "-3", "10"))
            bound = self.one(("0", "3", "100000", "2147483647", "p0", "1.5"))
            cmp = self.one(("<", "<=", ">", ">=", "!="))
            update = self.one((f"{var}++", f"{var}--", f"++{var}", f"{var} += 2",
                               f"{var} -= 1", f"{var} += 0", f"{var} = {var} * 2"))
        elif self.p(0.7):  # counting up
            start, bound = self.one(("0", "1", "-3")), self.one(("0", "1", "3", "5"))
            cmp = self.one(("<", "<=", "!=")) if start == "0" else self.one(("<", "<="))
            update = self.one((f"{var}++", f"++{var}", f"{var} += 1"))
        else:  # counting down
            start, bound = self.one(("3", "4")), self.one(("0", "1", "-1"))
            cmp = self.one((">", ">="))
            update = self.one((f"{var}--", f"--{var}", f"{var} -= 1", f"{var} -= 2"))
        self.scopes.append({var: "int"})
        self.fixed.add(var)
        body = " ".join(self.block(ret, depth - 1, self.int_in(0, 3)))
        self.scopes.pop()
        return f"for (int {var} = {start}; {var} {cmp} {bound}; {update}) {{ {body} }}"

    # ---- functions -------------------------------------------------------------------------
    def function(self, name: str, ret: str, params: tuple[tuple[str, str], ...]) -> str:
        self.scopes = [dict(self.globals), {n: t for t, n in params}]
        body = self.block(ret, 2, self.int_in(0, 5))
        if not self.p(self.bad / 2):
            body.append(f"return {self.expr(ret, 3)};")
        self.scopes = []
        plist = ", ".join(f"{t} {n}" for t, n in params)
        return f"{ret} {name}({plist}) {{\n    " + "\n    ".join(body) + "\n}"

    def params(self, types) -> tuple[tuple[str, str], ...]:
        return tuple((self.one(types), f"p{i}") for i in range(self.int_in(0, 3)))


@st.composite
def programs(draw, bad: float = 0.05) -> str:
    """A whole program: consts, helpers (called or not) and `main`."""
    g = _Gen(draw, bad)
    items = []
    for _ in range(draw(st.integers(0, 2))):
        t = g.one(ALL_TYPES)
        name = g.fresh("K")
        g.scopes = [dict(g.globals)]
        items.append(f"const {t} {name} = {g.expr(t, 2)};")
        g.scopes = []
        g.globals[name] = t
    for _ in range(draw(st.integers(0, 3))):
        name = g.fresh("f")
        ret = g.one(ALL_TYPES)
        params = g.params(ALL_TYPES)
        if g.p(bad):  # recursion, on purpose
            g.functions[name] = (ret, tuple(t for t, _ in params))
        text = g.function(name, ret, params)
        g.functions[name] = (ret, tuple(t for t, _ in params))
        items.append(text)
    ret = g.one(VALUE_TYPES) if not g.p(bad) else g.one(("int", "void"))
    params = g.params(VALUE_TYPES if not g.p(bad) else ALL_TYPES)
    items.append(g.function("main", ret, params))
    return "\n\n".join(items) + "\n"
