"""Source text → `syntax.Module`, with lark's LALR parser and positions on every node.

lark's LALR parser and its non-recursive transformer build the tree with explicit stacks,
so 5,000-deep expressions parse without recursion limits.
Syntax errors become located `CompileError`s with friendly wording for common mistakes.
"""
from __future__ import annotations

import difflib
import hashlib
import io
import os
from functools import lru_cache
from pathlib import Path

import lark
from lark import Lark, Token, v_args
from lark.visitors import Transformer_NonRecursive
from lark.exceptions import UnexpectedCharacters, UnexpectedInput, UnexpectedToken

from . import syntax as S
from .diagnostics import CompileError, Note, SourceMap, Span, error
from .fileio import atomic_write, cache_root
from .types import INT_MAX

GRAMMAR_PATH = Path(__file__).with_name("grammar.lark")


def _span(file: str, meta) -> Span:
    return Span(file, meta.line, meta.column, meta.end_line, meta.end_column)


def _tok_span(file: str, tok: Token) -> Span:
    return Span(file, tok.line, tok.column, tok.end_line, tok.end_column)


@v_args(meta=True)
class _Build(Transformer_NonRecursive):
    """Parse-tree callbacks: each returns the syntax node for one grammar rule."""

    def __init__(self):
        super().__init__()
        self.file = "<input>"
        self.errors: list = []  # located problems found while building (too-large literals)

    def _s(self, meta) -> Span:
        return _span(self.file, meta)

    # expressions
    def float_lit(self, meta, ch):
        return S.Num(float(ch[0]), False, self._s(meta))

    def int_lit(self, meta, ch):
        digits = str(ch[0]).lstrip("0") or "0"
        # Check the length first: int() refuses strings of over 4,300 digits.
        if len(digits) > 19 or int(digits) > INT_MAX:
            short = digits if len(digits) <= 30 else f"{digits[:12]}...({len(digits)} digits)"
            self.errors.append(error(
                f"integer literal {short} is too large: compile-time ints are 64-bit (at most "
                f"{INT_MAX}); write a float instead, e.g. {digits[0]}.{digits[1:4] or '0'}e"
                f"{len(digits) - 1}", self._s(meta)))
            return S.Num(0, True, self._s(meta))
        return S.Num(int(digits), True, self._s(meta))

    def bool_lit(self, meta, ch):
        return S.BoolLit(ch[0] == "true", self._s(meta))

    def name(self, meta, ch):
        return S.Name(str(ch[0]), self._s(meta))

    def unop(self, meta, ch):
        return S.Unary(str(ch[0]), ch[1], self._s(meta))

    def binop(self, meta, ch):
        return S.Binary(str(ch[1]), ch[0], ch[2], self._s(meta), _tok_span(self.file, ch[1]))

    or_op = binop
    and_op = binop

    def ternary(self, meta, ch):
        return S.Ternary(ch[0], ch[1], ch[2], self._s(meta))

    def member(self, meta, ch):
        return S.Member(ch[0], str(ch[1]), self._s(meta), _tok_span(self.file, ch[1]))

    def index(self, meta, ch):
        return S.Index(ch[0], ch[1], self._s(meta))

    def call(self, meta, ch):
        args = tuple(a for a in ch[1:] if a is not None)
        return S.Call(str(ch[0]), args, self._s(meta), _tok_span(self.file, ch[0]))

    # statements
    def type(self, meta, ch):
        return S.TypeRef(str(ch[0]), self._s(meta))

    def lv_name(self, meta, ch):
        return S.Name(str(ch[0]), self._s(meta))

    def lv_member(self, meta, ch):
        return S.Member(ch[0], str(ch[1]), self._s(meta), _tok_span(self.file, ch[1]))

    def lv_index(self, meta, ch):
        return S.Index(ch[0], ch[1], self._s(meta))

    def var_decl(self, meta, ch):
        is_const = isinstance(ch[0], Token) and ch[0].type == "CONST"
        if is_const:
            ch = ch[1:]
        typ, name, init = (list(ch) + [None])[:3]
        return S.VarDecl(typ, str(name), init, is_const, self._s(meta), _tok_span(self.file, name))

    def assign(self, meta, ch):
        return S.Assign(ch[0], str(ch[1]), ch[2], self._s(meta))

    def if_stmt(self, meta, ch):
        return S.If(ch[0], ch[1], ch[2] if len(ch) > 2 else None, self._s(meta))

    def for_init(self, meta, ch):
        return (ch[0], str(ch[1]), ch[2])

    def for_assign(self, meta, ch):
        target = S.Name(str(ch[0]), _tok_span(self.file, ch[0]))
        return S.Assign(target, str(ch[1]), ch[2], self._s(meta))

    def _incdec(self, meta, name: Token, op: Token):
        span = self._s(meta)
        one = S.Num(1, True, _tok_span(self.file, op))
        return S.Assign(S.Name(str(name), _tok_span(self.file, name)), op[0] + "=", one, span)

    def for_post(self, meta, ch):
        return self._incdec(meta, ch[0], ch[1])

    def for_pre(self, meta, ch):
        return self._incdec(meta, ch[1], ch[0])

    def for_stmt(self, meta, ch):
        (typ, var, start), cond, update, body = ch
        return S.For(typ, var, start, cond, update, body, self._s(meta))

    def return_stmt(self, meta, ch):
        return S.Return(ch[0] if ch else None, self._s(meta))

    def block(self, meta, ch):
        return S.Block(tuple(ch), self._s(meta))

    # top level
    def param(self, meta, ch):
        return S.Param(ch[0], str(ch[1]), self._s(meta))

    def function(self, meta, ch):
        ret, name, *rest = ch
        params = tuple(p for p in rest[:-1] if p is not None)
        return S.Function(ret, str(name), params, rest[-1], self._s(meta), _tok_span(self.file, name))

    def const_decl(self, meta, ch):
        _const, typ, name, value = ch
        return S.ConstDecl(typ, str(name), value, self._s(meta), _tok_span(self.file, name))

    def import_decl(self, meta, ch):
        return S.Import(str(ch[0])[1:-1], self._s(meta))

    def start(self, meta, ch):
        return S.Module(self.file, tuple(ch))


@lru_cache(maxsize=1)
def _parser() -> tuple[Lark, _Build]:
    return _lalr(GRAMMAR_PATH.read_text()), _Build()


def _lalr(grammar: str) -> Lark:
    """The LALR parser of `grammar`. Building its tables takes 70-130 ms, more than a whole
    `shd check`, so they are kept in the cache folder, under a name made of the grammar's
    and lark's versions, and loaded in a few ms; a cache that cannot be read or written
    only costs the build."""
    key = hashlib.blake2b(f"{lark.__version__}\0{grammar}".encode(), digest_size=10).hexdigest()
    path = cache_root() / "grammar" / f"shd-{key}.lark"
    if not os.environ.get("SHD_NO_CACHE"):
        try:
            with open(path, "rb") as f:
                return Lark.load(f)
        except Exception:  # noqa: BLE001 - missing, unreadable or from another lark: rebuild
            pass
    parser = Lark(grammar, parser="lalr", lexer="basic", propagate_positions=True,
                  maybe_placeholders=True)
    if not os.environ.get("SHD_NO_CACHE"):
        data = io.BytesIO()
        parser.save(data)
        try:
            atomic_write(path, data.getvalue())
        except OSError:
            pass
    return parser


def parse(text: str, file: str = "<input>", sources: SourceMap | None = None) -> S.Module:
    """Parse one .shd file. Raises CompileError (with the source attached) on a syntax error.

    CRLF and lone CR line ends count as LF, so that lines are numbered the same in every
    editor and in the source lines that diagnostics quote."""
    text = normalize_newlines(text)
    sources = sources or SourceMap()
    sources.add(file, text)
    try:
        return (_parse_cached if len(text) <= CACHED_TEXT else _parse)(text, file)
    except CompileError as exc:
        raise CompileError(exc.diagnostics, sources) from None


# Every compile of a scene parses the same stdlib modules again; a syntax tree is immutable,
# so one parse per (text, file) serves them all. Only short texts are kept (a fuzz input can
# be megabytes), and only successful parses (lru_cache keeps no exceptions).
CACHED_TEXT = 64 * 1024


def _parse(text: str, file: str) -> S.Module:
    if "\x00" in text:
        at = text.index("\x00")
        line = text.count("\n", 0, at) + 1
        col = at - (text.rfind("\n", 0, at) + 1) + 1
        span = Span(file, line, col, line, col + 1)
        raise CompileError([error("file contains a NUL byte: is this a binary file?", span)])
    inline, builder = _parser()
    builder.file = file
    builder.errors = []
    try:
        tree = inline.parse(text)
    except UnexpectedInput as exc:
        raise CompileError([_friendly(exc, text, file, inline)]) from None
    module = builder.transform(tree)
    if builder.errors:
        raise CompileError(builder.errors)
    return module


_parse_cached = lru_cache(maxsize=256)(_parse)


def normalize_newlines(text: str) -> str:
    return text.replace("\r\n", "\n").replace("\r", "\n")


# ---- friendly syntax errors ----------------------------------------------------------------
_PRETTY = {
    "SEMICOLON": "';'", "LPAR": "'('", "RPAR": "')'", "LBRACE": "'{'", "RBRACE": "'}'",
    "LSQB": "'['", "RSQB": "']'", "COMMA": "','", "DOT": "'.'", "COLON": "':'", "QMARK": "'?'",
    "NAME": "a name", "FLOAT": "a number", "INT": "a number", "TYPE_NAME": "a type name",
    "ASSIGN": "'='", "COMPOUND": "'+='", "EQ_OP": "'=='", "REL_OP": "a comparison", "ADD_OP": "'+' or '-'",
    "MUL_OP": "'*' or '/'", "UNARY_OP": "'!'", "STRING": "a string", "INCDEC": "'++'",
    "TRUE": "'true'", "FALSE": "'false'", "CONST": "'const'", "$END": "end of file",
    "IF": "'if'", "ELSE": "'else'", "FOR": "'for'", "RETURN": "'return'", "IMPORT": "'import'",
    "OROR": "'||'", "ANDAND": "'&&'",
}
_CHAR_HINTS = {
    "%": "'%' is not an operator in shd; use mod(x, y)",
    "&": "unexpected '&'; the logical and is '&&'",
    "|": "unexpected '|'; the logical or is '||'",
    "^": "'^' is not an operator in shd; use pow(x, y)",
    '"': "unterminated string",
    "#": "preprocessor directives are not supported; use 'import \"name\";' and 'const'",
}


def _pretty_token(tok: Token) -> str:
    if tok.type == "$END":
        return "end of file"
    return f"'{tok.value}'"


def _expected_list(expected: set[str]) -> str:
    names = sorted({_PRETTY.get(e, e.lower()) for e in expected})
    if len(names) > 6:
        names = names[:6] + ["..."]
    return ", ".join(names)


def _tokens_before(lexer: Lark, text: str, pos: int) -> list[Token]:
    toks: list[Token] = []
    try:
        for tok in lexer.lex(text):
            if tok.start_pos >= pos:
                break
            toks.append(tok)
    except UnexpectedInput:
        pass
    return toks


def _unterminated_comment(text: str, file: str, upto: int):
    """The place of a '/*' before `upto` that has no '*/' (outside // comments), if any."""
    i = 0
    while i < upto:
        if text.startswith("//", i):
            nl = text.find("\n", i)
            i = len(text) if nl < 0 else nl
        elif text.startswith("/*", i):
            end = text.find("*/", i + 2)
            if end < 0:
                line = text.count("\n", 0, i) + 1
                col = i - (text.rfind("\n", 0, i) + 1) + 1
                return error("unterminated comment: '/*' has no matching '*/'",
                             Span(file, line, col, line, col + 2))
            i = end + 2
        else:
            i += 1
    return None


_UNSUPPORTED = {
    "while": "'while' loops are not supported; use a for loop with constant bounds",
    "do": "'do' loops are not supported; use a for loop with constant bounds",
    "switch": "'switch' is not supported; use if/else or select()",
    "break": "'break' is not supported (loops are unrolled); use if/else inside the loop",
    "continue": "'continue' is not supported (loops are unrolled); use if/else inside the loop",
    "struct": "'struct' is not supported; pass vectors and floats",
    "discard": "'discard' is not supported",
}
_ENDS_EXPR = {"NAME", "FLOAT", "INT", "RPAR", "RSQB", "TRUE", "FALSE"}
_STARTS_STMT = {"TYPE_NAME", "IF", "FOR", "RETURN", "CONST", "RBRACE"}
_TYPE_NAMES = ["float", "bool", "int", "vec2", "vec3", "vec4"]


def _friendly(exc: UnexpectedInput, text: str, file: str, lexer: Lark):
    pos = getattr(exc, "pos_in_stream", None) or 0
    if isinstance(exc, UnexpectedToken) and exc.token.type == "$END":
        pos = len(text)
    comment = _unterminated_comment(text, file, max(pos, 1) + 1)
    if comment is not None:
        return comment
    if isinstance(exc, UnexpectedCharacters):
        char = text[exc.pos_in_stream] if exc.pos_in_stream < len(text) else "?"
        span = Span(file, exc.line, exc.column, exc.line, exc.column + 1)
        hint = _CHAR_HINTS.get(char)
        if hint is None and (ord(char) < 32 or ord(char) > 126):
            hint = f"unexpected character U+{ord(char):04X} (is this a binary or non-ASCII file?)"
        return error(hint or f"unexpected character '{char}'", span)
    if not isinstance(exc, UnexpectedToken):
        span = Span(file, exc.line, exc.column, exc.line, exc.column + 1)
        return error("syntax error", span)
    tok, expected = exc.token, set(exc.expected)
    toks = _tokens_before(lexer, text, pos)
    prev = toks[-1] if toks else None
    before = toks[-2] if len(toks) > 1 else None
    depth = sum(t.type == "LBRACE" for t in toks) - sum(t.type == "RBRACE" for t in toks)
    if tok.type == "$END":
        lines = text.split("\n")
        if len(lines) > 1 and lines[-1] == "":
            lines.pop()  # the end of the last line, not the empty line after its '\n'
        line, col = len(lines), len(lines[-1]) + 1
        span = Span(file, line, col, line, col + 1)
        if depth > 0:
            return error(f"unexpected end of file: {depth} unclosed '{{'", span)
        return error(f"unexpected end of file; expected {_expected_list(expected)}", span)
    span = _tok_span(file, tok)
    after = (Span(file, prev.end_line, prev.end_column, prev.end_line, prev.end_column + 1)
             if prev is not None else span)
    if prev is not None and prev.type == "NAME" and prev.value in _UNSUPPORTED:
        return error(_UNSUPPORTED[prev.value], _tok_span(file, prev))
    if tok.type == "TYPE_NAME" and prev is not None and prev.type == "TYPE_NAME" and depth > 0:
        return error(f"'{tok.value}' is a type name and cannot be used as a name", span)
    if (tok.type == "LPAR" and prev is not None and prev.type == "NAME" and before is not None
            and before.type == "TYPE_NAME" and depth > 0):
        return error(f"expected '}}' before the definition of '{prev.value}': {depth} '{{' "
                     "still open", _tok_span(file, before))
    parens = sum(t.type == "LPAR" for t in toks) - sum(t.type == "RPAR" for t in toks)
    if parens > 0 and "RPAR" in expected and tok.type in {"LBRACE", "SEMICOLON", "RBRACE"}:
        return error(f"expected ')' before {_pretty_token(tok)}", span)
    if prev is not None and "SEMICOLON" in expected and (tok.line > prev.end_line or tok.type == "RBRACE"):
        return error(f"expected ';' after {_pretty_token(prev)}", after)
    if prev is not None and prev.type in _ENDS_EXPR and tok.type in _STARTS_STMT and depth > 0:
        return error(f"expected ';' after {_pretty_token(prev)}", after)
    if tok.type == "INCDEC":
        name = prev.value if prev is not None and prev.type == "NAME" else None
        if name:
            return error(f"'{tok.value}' is only allowed as a for-loop update; write "
                         f"{name} {tok.value[0]}= 1", span)
        return error(f"'{tok.value}' is only allowed as a for-loop update (for a double "
                     "negation write '- -x')", span)
    if tok.type == "LPAR" and prev is not None and prev.type == "NAME" and "ASSIGN" in expected:
        return error("a call on its own is not a statement: shd functions have no side effects",
                     span)
    if tok.type == "NAME" and prev is not None and prev.type == "NAME" and "ASSIGN" in expected:
        return error(f"unknown type '{prev.value}'", _tok_span(file, prev),
                     *_type_suggestion(prev.value))
    if "ASSIGN" in expected and tok.type == "SEMICOLON" and "RPAR" not in expected:
        return error("an expression on its own is not a statement; expected an assignment", span)
    if tok.type == "ASSIGN" and depth > 0:
        return error("'=' assigns and is not allowed inside an expression; use '==' to compare",
                     span)
    if prev is not None and prev.type == "NAME" and tok.type == "ASSIGN" and expected == {"LPAR"}:
        return error("global variables must be declared 'const'", span)
    if tok.type == "TYPE_NAME" and "NAME" in expected:
        return error(f"'{tok.value}' is a type name and cannot be used as a name", span)
    if tok.type in {"IF", "FOR", "RETURN", "IMPORT"} and "NAME" in expected and depth > 0:
        return error(f"{_pretty_token(tok)} is a keyword and cannot be used as a name", span)
    if tok.type in {"IF", "FOR", "RETURN"} and depth == 0:
        return error(f"{_pretty_token(tok)} is only allowed inside a function body", span)
    if tok.type == "ELSE":
        return error("'else' without a matching 'if'", span)
    if tok.type == "RPAR" and prev is not None and prev.type == "COMMA":
        return error("expected an argument after ','; remove the trailing comma", span)
    if tok.type == "RPAR" and prev is not None and prev.type == "LPAR":
        return error("expected an expression inside '()'", span)
    if tok.type == "RPAR" and parens <= 0:
        return error("unmatched ')'", span)
    if tok.type == "RBRACE" and depth <= 0:
        return error("unmatched '}'", span)
    if tok.type == "RBRACE":
        return error(f"unexpected '}}'; expected {_expected_list(expected)}", span)
    return error(f"unexpected {_pretty_token(tok)}; expected {_expected_list(expected)}", span)


def _type_suggestion(name: str) -> tuple[Note, ...]:
    close = difflib.get_close_matches(name, _TYPE_NAMES, n=1)
    return (Note(f"did you mean '{close[0]}'?"),) if close else ()


__all__ = ["parse", "GRAMMAR_PATH", "Note"]
