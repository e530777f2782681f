"""fuzz_mutate: bad programs made from good ones.

Seeds are the .shd files under examples/, stdlib/ and tests/programs/, split into tokens by
shd's own lexer. Each mutation kind is a function (rng, seed) -> (text or bytes, extra files):
token edits (delete, duplicate, swap, replace with another real token), byte-level damage
(truncation, random bytes, unicode, NUL, odd line ends), number literals that are huge, tiny
or malformed, deep nesting (expressions, blocks, if/for, call chains, fan-out, nested loops),
long identifiers and literals, unbalanced brackets, comments and strings, imports (missing,
self, cyclic, directories, binary files, broken files, other seeds), vector constructors and
swizzles with the wrong lane count, select() and call arity misuse, and stacks of several.
Everything is a pure function of the rng, so an input id and a seed reproduce it.
"""
from __future__ import annotations

import functools
import random
from dataclasses import dataclass
from pathlib import Path

from fuzz_check import MAIN_NAME, ROOT, SEED_DIRS, Input


@dataclass(frozen=True)
class Tok:
    type: str
    value: str
    start: int
    end: int


@dataclass(frozen=True)
class Seed:
    source: str  # examples, stdlib or tests/programs
    path: str  # relative to the repository
    text: str
    toks: tuple[Tok, ...]

    @property
    def reldir(self) -> str:
        return str(Path(self.path).parent)


def load_seeds() -> list[Seed]:
    from shd_lang.parser import _parser

    lexer = _parser()[0]
    seeds = []
    for top in SEED_DIRS:
        for p in sorted((ROOT / top).rglob("*.shd")):
            text = p.read_text()
            toks = tuple(Tok(t.type, str(t), t.start_pos, t.end_pos) for t in lexer.lex(text))
            seeds.append(Seed(top, str(p.relative_to(ROOT)), text, toks))
    return seeds


def token_pool(seeds: list[Seed]) -> list[str]:
    """Every distinct token text of the seeds, plus keywords and operators they may lack."""
    pool = {t.value for s in seeds for t in s.toks}
    pool |= {"if", "else", "for", "return", "import", "const", "void", "int", "bool", "while",
             "break", "struct", "true", "false", "?", ":", "++", "--", "+=", "/=", "!", "!=",
             "&&", "||", "==", "<=", ">=", "%", "^", "&", "|", "#", "~", "@", "$", "\\", "`"}
    return sorted(pool)


ODD_NUMBERS = (
    "1e999", "1e-999", "-1e999", "1e308", "1.7976931348623157e308", "4.9e-324", "2e-308",
    "0x1F", "0b101", "0o17", "1_000", "99999999999999999999999", "9223372036854775807",
    "9223372036854775808", "18446744073709551616", "2147483648", "1" + "0" * 400,
    "1" + "0" * 400 + ".0", "9" * 4400, "0" * 4400 + "1", "1e99999999999999999999", "1.0.0",
    "1.", ".5", "1e", "1e+", ".e5", "00000012", "0.0", "-0.0", "1.0f", "1.0e-5f", "NaN", "inf",
    "3.14159265358979323846264338327950288419716939937510582097494459230781640628620899",
)
UNICODE = ("é", "ü", "𝑥", "\u200b", "\u2028", "\u2029", "\ufeff", "\u00a0", "\u202e", "\u0301",
           "😀", "\u0085", "\x0b", "\x0c", "\x1c", "\r", "\t", "\x7f", "\u3000", "ｘ", "Ω")
MAX_GROWTH = 1_000_000  # characters a mutation may add (inputs stay a few MB at most)
BRACKETS = ("(", ")", "{", "}", "[", "]", "/*", "*/", "//", '"', "?", ":", ",", ";", "'")
TYPES = ("float", "bool", "int", "vec2", "vec3", "vec4", "void")


def _splice(text: str, start: int, end: int, new: str) -> str:
    return text[:start] + new + text[end:]


def _pick(rng: random.Random, toks, types=None) -> Tok | None:
    cands = [t for t in toks if types is None or t.type in types]
    return rng.choice(cands) if cands else None


# ---- token edits ---------------------------------------------------------------------------
def token_delete(rng, seed):
    text = seed.text
    for t in sorted(rng.sample(seed.toks, min(len(seed.toks), rng.randint(1, 3))),
                    key=lambda t: -t.start):
        text = _splice(text, t.start, t.end, "")
    return text, ()


def token_duplicate(rng, seed):
    t = rng.choice(seed.toks)
    return _splice(seed.text, t.end, t.end, " " + t.value), ()


def token_swap(rng, seed):
    toks = seed.toks
    i = rng.randrange(len(toks) - 1)
    j = i + 1 if rng.random() < 0.5 else rng.randrange(len(toks))
    a, b = sorted((toks[i], toks[j]), key=lambda t: t.start)
    if a is b:
        return seed.text, ()
    text = seed.text
    return text[:a.start] + b.value + text[a.end:b.start] + a.value + text[b.end:], ()


def make_token_replace(pool: list[str]):
    def token_replace(rng, seed):
        t = rng.choice(seed.toks)
        same_kind = [u.value for u in seed.toks if u.type == t.type]
        new = rng.choice(same_kind) if rng.random() < 0.4 else rng.choice(pool)
        return _splice(seed.text, t.start, t.end, new), ()
    return token_replace


# ---- byte-level damage -------------------------------------------------------------------
def truncate(rng, seed):
    data = seed.text.encode()
    return data[: rng.randrange(len(data) + 1)], ()


def insert_bytes(rng, seed):
    data = seed.text.encode()
    pos = rng.randrange(len(data) + 1)
    junk = bytes(rng.randrange(256) for _ in range(rng.randint(1, 8)))
    return data[:pos] + junk + data[pos:], ()


def insert_unicode(rng, seed):
    pos = rng.randrange(len(seed.text) + 1)
    junk = "".join(rng.choice(UNICODE) for _ in range(rng.randint(1, 3)))
    if rng.random() < 0.1:  # a lone surrogate: not encodable as UTF-8, so invalid bytes
        return (seed.text[:pos].encode() + "\ud800".encode("utf-8", "surrogatepass")
                + seed.text[pos:].encode()), ()
    return _splice(seed.text, pos, pos, junk), ()


def insert_nul(rng, seed):
    pos = rng.randrange(len(seed.text) + 1)
    return _splice(seed.text, pos, pos, "\x00"), ()


def line_ends(rng, seed):
    new = rng.choice(("\r\n", "\r", "\n\r", "\x0c\n", "\u2028", "\x85", "\n\x0b"))
    if rng.random() < 0.5:
        return seed.text.replace("\n", new), ()
    lines = seed.text.split("\n")
    k = rng.randrange(len(lines))
    return "\n".join(lines[:k]) + new + "\n".join(lines[k:]), ()


# ---- numbers, names, literals --------------------------------------------------------------
def odd_number(rng, seed):
    t = _pick(rng, seed.toks, {"FLOAT", "INT"})
    if t is None:
        return token_duplicate(rng, seed)
    return _splice(seed.text, t.start, t.end, rng.choice(ODD_NUMBERS)), ()


@dataclass(frozen=True)
class Sizes:
    """How big the nesting and long-name mutations get (the CI share uses smaller ones)."""

    depths: tuple[int, ...] = (50, 100, 300, 1000, 3000, 10_000, 30_000)
    name_lengths: tuple[int, ...] = (256, 1000, 10_000, 100_000, 300_000)
    fan_out: tuple[int, ...] = (20, 30, 64)  # functions calling the next one twice
    loop_trips: int = 1000  # of each of 2 or 3 nested loops


SMALL = Sizes(depths=(50, 100, 300), name_lengths=(256, 1000, 10_000), fan_out=(6, 10),
              loop_trips=20)


def long_identifier(rng, seed, sizes: Sizes = Sizes()):
    n = rng.choice(sizes.name_lengths)
    t = _pick(rng, seed.toks, {"NAME"})
    if t is None:
        return token_duplicate(rng, seed)
    uses = [u for u in seed.toks if u.value == t.value]
    every = rng.random() < 0.5  # every use, so the program may stay valid
    if every:
        n = max(len(t.value) + 1, min(n, MAX_GROWTH // len(uses)))
    new = (t.value * (n // max(1, len(t.value)) + 1))[:n]
    if every:
        parts, at = [], 0
        for u in uses:
            parts += [seed.text[at:u.start], new]
            at = u.end
        return "".join(parts) + seed.text[at:], ()
    return _splice(seed.text, t.start, t.end, new), ()


# ---- nesting -------------------------------------------------------------------------------
def _after_brace(rng, seed) -> int | None:
    """A position just inside a function body (after a '{' at depth >= 1), if any."""
    cands = [t.end for t in seed.toks if t.type == "LBRACE"]
    return rng.choice(cands) if cands else None


def deep_nesting(rng, seed, sizes: Sizes = Sizes()):
    n = rng.choice(sizes.depths)
    form = rng.choice(("parens", "unary", "not", "calls", "ternary", "index", "blocks", "if",
                       "if_dead", "for", "for_zero", "call_chain", "fan_out", "nested_loops",
                       "vec", "swizzle"))
    if form in ("parens", "unary", "not", "calls", "ternary", "index", "vec", "swizzle"):
        t = _pick(rng, seed.toks, {"NAME", "FLOAT", "INT", "TRUE", "FALSE"})
        if t is None:
            return token_duplicate(rng, seed)
        v = t.value
        new = {"parens": "(" * n + v + ")" * n, "unary": "-" * n + v, "not": "!" * n + v,
               "calls": "abs(" * n + v + ")" * n,
               "ternary": "true ? " * n + v + " : 0.0" * n,
               "index": "vec4(" * n + v + ")[0]" * n, "vec": "vec3(" * n + v + ")" * n,
               "swizzle": "(" + v + ")" + ".xyz" * n}[form]
        return _splice(seed.text, t.start, t.end, new), ()
    if form in ("call_chain", "fan_out"):
        k = min(n, 2000) if form == "call_chain" else rng.choice(sizes.fan_out)
        call = ("__d{j}(v) + __d{j}(v * 2.0)" if form == "fan_out" else "__d{j}(v) + 1.0")
        fns = [f"float __d{k}(float v) {{ return v; }}"]
        fns += [f"float __d{i}(float v) {{ return {call.format(j=i + 1)}; }}" for i in range(k)]
        return seed.text + "\n" + "\n".join(reversed(fns)) + "\n", ()
    pos = _after_brace(rng, seed)
    if pos is None:
        return token_duplicate(rng, seed)
    if form == "nested_loops":
        m = rng.choice((2, 3))
        body = "".join(f"for (int __i{i} = 0; __i{i} < {sizes.loop_trips}; __i{i}++) {{ "
                       for i in range(m))
        new = body + "float __z = 1.0; __z = __z * 2.0; " + "} " * m
    else:
        open_, close = {"blocks": ("{ ", "} "), "if": ("if (1.0 < 2.0) { ", "} "),
                        "if_dead": ("if (false) { ", "} "),
                        "for": ("for (int __k = 0; __k < 1; __k++) { ", "} "),
                        "for_zero": ("for (int __k = 0; __k < 0; __k++) { ", "} ")}[form]
        new = open_ * n + "float __z = 1.0; " + close * n
    return _splice(seed.text, pos, pos, new), ()


def unbalanced(rng, seed):
    text = seed.text
    for _ in range(rng.randint(1, 3)):
        t = rng.choice(seed.toks)
        pos = t.start if rng.random() < 0.5 else t.end
        pos = min(pos, len(text))
        text = _splice(text, pos, pos, rng.choice(BRACKETS))
    return text, ()


# ---- imports -------------------------------------------------------------------------------
def make_imports(seeds: list[Seed]):
    def imports(rng, seed):
        depth = len(Path(seed.reldir).parts)
        up = "../" * depth
        other = rng.choice(seeds)
        form = rng.choice(("missing", "missing_module", "self", "cycle", "cycle3", "empty",
                           "directory", "long", "binary", "broken", "other_seed", "twice",
                           "outside", "absolute", "in_function", "stdlib_dir", "nul_name"))
        extra: tuple = ()
        if form == "missing":
            line = 'import "no_such_file.shd";'
        elif form == "missing_module":
            line = 'import "no_such_module";'
        elif form == "self":
            line = f'import "{MAIN_NAME}";'
        elif form == "cycle":
            line = 'import "__fuzz_b.shd";'
            extra = (("__fuzz_b.shd", f'import "{MAIN_NAME}";\nfloat __b(float v) {{ return v; }}\n'.encode()),)
        elif form == "cycle3":
            line = 'import "__fuzz_b.shd";'
            extra = (("__fuzz_b.shd", b'import "sub/__fuzz_c.shd";\n'),
                     ("sub/__fuzz_c.shd", f'import "../{MAIN_NAME}";\n'.encode()))
        elif form == "empty":
            line = rng.choice(('import "";', 'import ".shd";', 'import " ";', 'import ".";'))
        elif form == "directory":
            line = 'import "__fuzz_dir.shd";'
            extra = (("__fuzz_dir.shd/", b""),)
        elif form == "long":
            line = f'import "{"x" * rng.choice((255, 300, 5000))}{rng.choice((".shd", ""))}";'
        elif form == "binary":
            line = 'import "__fuzz_bin.shd";'
            extra = (("__fuzz_bin.shd", bytes(rng.randrange(256) for _ in range(64))),)
        elif form == "broken":
            line = 'import "__fuzz_broken.shd";'
            data = other.text.encode()
            extra = (("__fuzz_broken.shd", data[: rng.randrange(len(data) + 1)]),)
        elif form == "other_seed":
            line = f'import "{up}{other.path}";'
        elif form == "twice":
            line = 'import "math";\nimport "math";\nimport "camera";'
        elif form == "outside":
            line = 'import "' + "../" * 30 + 'etc/passwd.shd";'
        elif form == "absolute":
            line = f'import "{ROOT / other.path}";'
        elif form == "in_function":
            pos = _after_brace(rng, seed)
            if pos is not None:
                return _splice(seed.text, pos, pos, ' import "math"; '), ()
            line = 'import "math"'
        elif form == "stdlib_dir":
            line = rng.choice(('import "geometry";', 'import "geometry/";', 'import "../stdlib/math";',
                               'import "geometry/plane";'))
        else:
            line = 'import "a\x00b.shd";'
        where = 0 if rng.random() < 0.7 else len(seed.text)
        return _splice(seed.text, where, where, line + "\n"), extra
    return imports


# ---- vectors, select, calls --------------------------------------------------------------
def _call_args(toks, i) -> tuple[int, list[tuple[int, int]]] | None:
    """For a call whose '(' is toks[i]: index of its ')' and the token ranges of its args."""
    depth, start, args = 0, i + 1, []
    for j in range(i, len(toks)):
        if toks[j].type in ("LPAR", "LSQB"):
            depth += 1
        elif toks[j].type in ("RPAR", "RSQB"):
            depth -= 1
            if depth == 0:
                if j > start:
                    args.append((start, j))
                return j, args
        elif toks[j].type == "COMMA" and depth == 1:
            args.append((start, j))
            start = j + 1
    return None


def _mutate_call(rng, seed, names: set[str] | None, kinds: tuple[str, ...]):
    toks = seed.toks
    calls = [i for i in range(len(toks) - 1) if toks[i + 1].type == "LPAR"
             and toks[i].type in ("NAME", "TYPE_NAME") and (names is None or toks[i].value in names)]
    if not calls:
        return None
    i = rng.choice(calls) + 1
    found = _call_args(toks, i)
    if found is None:
        return None
    close, args = found
    text = seed.text
    src = [text[toks[a].start:toks[b - 1].end] for a, b in args]
    kind = rng.choice(kinds)
    if kind == "drop" and src:
        src.pop(rng.randrange(len(src)))
    elif kind == "add":
        src.insert(rng.randrange(len(src) + 1), rng.choice(src) if src else "1.0")
    elif kind == "none":
        src = []
    elif kind == "bool_first" and src:
        src[0] = rng.choice(("1.0", "vec2(1.0)", "1", "x"))
    elif kind == "swap" and len(src) >= 2:
        a, b = rng.sample(range(len(src)), 2)
        src[a], src[b] = src[b], src[a]
    elif kind == "many":
        size = sum(len(a) + 2 for a in src) or 1
        src = src * min(rng.choice((2, 10, 1000)), max(2, MAX_GROWTH // size))
    new = "(" + ", ".join(src) + ")"
    return _splice(text, toks[i].start, toks[close].end, new), ()


def vec_lanes(rng, seed):
    form = rng.choice(("type", "ctor", "swizzle"))
    if form == "ctor":
        out = _mutate_call(rng, seed, {"vec2", "vec3", "vec4"}, ("drop", "add", "none", "many"))
        if out is not None:
            return out
    if form == "swizzle":
        dots = [i for i in range(len(seed.toks) - 1)
                if seed.toks[i].type == "DOT" and seed.toks[i + 1].type == "NAME"]
        if dots:
            t = seed.toks[rng.choice(dots) + 1]
            sw = "".join(rng.choice("xyzwrgbastpq") for _ in range(rng.randint(1, 6)))
            return _splice(seed.text, t.start, t.end, sw), ()
    t = _pick(rng, seed.toks, {"TYPE_NAME"})
    if t is None:
        return token_duplicate(rng, seed)
    return _splice(seed.text, t.start, t.end, rng.choice(TYPES)), ()


def select_misuse(rng, seed):
    out = _mutate_call(rng, seed, {"select"}, ("drop", "add", "none", "bool_first", "swap"))
    if out is not None and rng.random() < 0.7:
        return out
    pos = _after_brace(rng, seed)
    if pos is None:
        return token_duplicate(rng, seed)
    stmt = rng.choice((
        "float __s = select(1.0, 2.0, 3.0);", "float __s = select(true, 2.0);",
        "vec3 __s = select(true, vec2(1.0), vec3(2.0));", "float __s = select(true, 1, 2.0);",
        "int __s = select(1.0 < 2.0, 1, 2);", "bool __s = select(true, true, 1.0);",
        "vec2 __s = select(vec2(1.0) < vec2(2.0), vec2(1.0), vec2(2.0));",
        "float __s = select(true, 1.0, 2.0, 3.0);", "float __s = true ? 1.0 : vec2(0.0);",
        "float __s = select();", "float __s = 1.0 ? 2.0 : 3.0;"))
    return _splice(seed.text, pos, pos, " " + stmt + " "), ()


def call_arity(rng, seed):
    out = _mutate_call(rng, seed, None, ("drop", "add", "none", "swap", "many"))
    return out if out is not None else token_delete(rng, seed)


# ---- the catalogue ---------------------------------------------------------------------------
class Mutator:
    """All mutation kinds over all seeds; `make(id, rng)` builds input number `id`."""

    def __init__(self, seeds: list[Seed] | None = None, sizes: Sizes = Sizes()):
        self.seeds = seeds if seeds is not None else load_seeds()
        pool = token_pool(self.seeds)
        self.kinds = {
            "token_delete": token_delete, "token_duplicate": token_duplicate,
            "token_swap": token_swap, "token_replace": make_token_replace(pool),
            "truncate": truncate, "insert_bytes": insert_bytes,
            "insert_unicode": insert_unicode, "insert_nul": insert_nul,
            "line_ends": line_ends, "odd_number": odd_number,
            "long_identifier": functools.partial(long_identifier, sizes=sizes),
            "deep_nesting": functools.partial(deep_nesting, sizes=sizes),
            "unbalanced": unbalanced, "imports": make_imports(self.seeds),
            "vec_lanes": vec_lanes, "select_misuse": select_misuse, "call_arity": call_arity,
        }
        self.stackable = [k for k in self.kinds if k not in ("deep_nesting", "long_identifier",
                                                             "truncate", "imports")]
        self.names = list(self.kinds) + ["stacked"]

    def make(self, id: int, rng: random.Random) -> Input:
        seed = self.seeds[rng.randrange(len(self.seeds))]
        kind = rng.choice(self.names)
        if len(seed.toks) < 2:
            kind = "truncate"
        if kind == "stacked":
            data, extra = self._stacked(rng, seed)
        else:
            data, extra = self.kinds[kind](rng, seed)
        if isinstance(data, str):
            data = data.encode("utf-8", "surrogatepass")
        return Input(id, seed.source, seed.path, kind, data, seed.reldir, tuple(extra))

    def _stacked(self, rng, seed):
        from shd_lang.parser import _parser

        lexer = _parser()[0]
        text, extra = seed.text, ()
        for _ in range(rng.randint(2, 4)):
            out, more = self.kinds[rng.choice(self.stackable)](rng, seed)
            extra += tuple(more)
            text = out.decode("utf-8", "replace") if isinstance(out, bytes) else out
            try:  # the next edit works on this text's tokens, if it still lexes
                toks = tuple(Tok(t.type, str(t), t.start_pos, t.end_pos) for t in lexer.lex(text))
            except Exception:  # noqa: BLE001 - lexing damaged text may fail; stop stacking
                break
            if len(toks) < 2:
                break
            seed = Seed(seed.source, seed.path, text, toks)
        return text, extra
