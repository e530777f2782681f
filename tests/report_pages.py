"""A hand-made tune result for the report tests: frontier.json contents, the images they
name, a parser that checks report.html's nesting and reads its tables, and a way to make
matplotlib look missing."""
import builtins
from html.parser import HTMLParser
from pathlib import Path

import numpy as np

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
TIMES = (0.1, 0.4, 0.7)
XSS = "<script>alert('x')</script>"


def measured(label, frame_ms, errors, *, transfer=None, image=None, ok=True, reason=None, nan=0,
             plain_ms=31.25, threads_ms=None):
    err = {f"{t:g}": e for t, e in zip(TIMES, errors)} if errors else {}
    tr = {f"{t:g}": e for t, e in zip(TIMES, transfer)} if transfer else {}
    return {"label": label, "frame_ms": frame_ms,
            "frame_ms_threads": threads_ms if threads_ms is not None
            else (frame_ms / 1.9 if frame_ms is not None else None),
            "ratio": frame_ms / plain_ms if frame_ms is not None else None,
            "errors": err, "error": float(np.mean(errors)) if errors else None,
            "transfer_errors": tr, "transfer_error": float(np.mean(transfer)) if transfer else None,
            "nan": nan, "image": image, "ok": ok, "reason": reason}


def frontier_member(search, vid, frame_ms, errors, genes, rho, **kw):
    v = measured(f"{search} #{vid}", frame_ms, errors, image=f"images/{search}-{vid}.png", **kw)
    v.update({"id": vid, "schedule": f"schedules/{search}-{vid}.json",
              "tuning": {"time_us": frame_ms * 6.5, "error": errors[1] * 1.05},
              "genes": dict(zip(("exact", "dorn", "gaussian", "mc"), genes)),
              "rho": dict(zip(("zero", "affine", "sampled"), rho))})
    return v


def fake_frontier() -> dict:
    ss = []
    for n, ms, e in ((2, 55.0, 0.150), (4, 104.0, 0.112), (8, 201.0, 0.080),
                     (16, 398.0, 0.057), (32, None, None)):
        if ms is None:
            v = measured(f"SS{n}", None, None, ok=False, reason="timed out after 480 s")
        else:
            v = measured(f"SS{n}", ms, [e * 1.02, e, e * 0.98], transfer=[e, e, e],
                         image=f"images/ss{n}.png")
        v["samples"] = n
        ss.append(v)
    ours = [
        frontier_member("ours", 3, 40.0, [0.110, 0.105, 0.100], (30, 5, 5, 0), (20, 2, 0),
                        transfer=[0.12, 0.11, 0.11]),
        frontier_member("ours", 12, 106.5625, [0.045, 0.044, 0.046], (8, 6, 20, 6), (15, 3, 2),
                        transfer=[0.05, 0.05, 0.06]),
        frontier_member("ours", 27, 180.0, [0.039, 0.038, 0.040], (5, 4, 21, 10), (10, 5, 5),
                        transfer=[0.04, 0.04, 0.05], nan=3),
        # no transfer measurement: nulls must show as dashes
        frontier_member("ours", 31, 350.0, [0.036, 0.035, 0.037], (2, 2, 16, 20), (12, 4, 4)),
    ]
    dorn = [
        frontier_member("dorn", 5, 38.0, [0.160, 0.150, 0.155], (30, 10, 0, 0), (20, 0, 0),
                        transfer=[0.16, 0.16, 0.16]),
        frontier_member("dorn", 40, 60.0, [0.100, 0.102, 0.098], (10, 30, 0, 0), (18, 1, 1),
                        transfer=[0.11, 0.11, 0.11]),
    ]
    return {
        "version": 1,
        "shader": "examples/checkerboard.shd",
        "scene": {"geometry": "plane", "parallax": "ripples"},
        "frame": {"width": 480, "height": 320, "times": list(TIMES), "time_frame": 0.4,
                  "paths": [1, 2], "truth_samples": 1000},
        "machine": {"cpu": "Fake CPU <X> @ 3.0GHz & friends", "cores": 2,
                    "compiler": "gcc 12.2", "flags": "-std=c11 -O2 -fno-math-errno",
                    "commit": "abc1234", "python": "3.11.7"},
        "command": "shd tune examples/checkerboard.shd --scene plane -o out/tune",
        "search": {"ours": {"evaluated": 800, "unique": 640, "failures": 3, "generations": 23,
                            "configured_generations": 20, "population": 40, "complete": True,
                            "wall_seconds": 512.3},
                   "dorn": {"evaluated": 160, "unique": 110, "failures": 0, "generations": 4,
                            "configured_generations": 20, "population": 40, "complete": False,
                            "wall_seconds": 300.0}},
        "threads": 2,
        "truth_images": {"0.4": "images/truth-t0.4.png"},
        "plain": measured("plain", 31.25, [0.190, 0.194, 0.198], transfer=[0.2, 0.2, 0.2],
                          image="images/plain.png"),
        "supersampling": ss,
        "ours": ours,
        "dorn": dorn,
        "failures": [
            {"search": "ours", "id": 17, "reason": f"build error: {XSS} & co",
             "genome": "0:mc(8)/zero 1:dorn/affine"},
            {"search": "dorn", "id": 9, "reason": "runtime error: signal 11 (SIGSEGV)",
             "genome": "0:dorn/zero"},
        ],
        "headline": {"ours_star": 12, "dorn_star": 40, "ss_star": 8,
                     "speedups": {"2": 1.4, "4": 2.6, "8": 11.25, "16": None, "32": None}},
    }


def all_images(data):
    yield from data["truth_images"].values()
    for v in [data["plain"], *data["supersampling"], *data["ours"], *data["dorn"]]:
        if v.get("image"):
            yield v["image"]


def block_matplotlib(monkeypatch):
    real = builtins.__import__

    def fake(name, *args, **kwargs):
        if name == "matplotlib" or name.startswith("matplotlib."):
            raise ImportError(f"No module named {name!r}")
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", fake)




class Page(HTMLParser):
    """Checks nesting, and collects text, attributes and the variants table."""

    VOID = {"meta", "br", "img", "link", "hr", "input"}

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.stack, self.errors, self.text = [], [], []
        self.srcs, self.hrefs, self.tags = [], [], set()
        self.tables, self._row, self._cell = [], None, None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.tags.add(tag)
        if tag == "img":
            self.srcs.append(a.get("src"))
        if tag == "a":
            self.hrefs.append(a.get("href"))
        if tag == "table":
            self.tables.append((a.get("class"), []))
        if tag == "tr":
            self._row = []
        if tag in ("td", "th"):
            self._cell = []
        if tag not in self.VOID:
            self.stack.append(tag)

    def handle_endtag(self, tag):
        if tag in self.VOID:
            return
        if not self.stack or self.stack[-1] != tag:
            self.errors.append(f"</{tag}> closes {self.stack[-1:]}")
            return
        self.stack.pop()
        if tag in ("td", "th") and self._row is not None:
            self._row.append("".join(self._cell).strip())
            self._cell = None
        if tag == "tr" and self.tables:
            self.tables[-1][1].append(self._row)
            self._row = None

    def handle_data(self, data):
        self.text.append(data)
        if self._cell is not None:
            self._cell.append(data)

    def table(self, cls):
        return next(rows for c, rows in self.tables if c == cls)


def parse(path: Path) -> tuple[str, Page]:
    src = path.read_text(encoding="utf-8")
    page = Page()
    page.feed(src)
    page.close()
    assert not page.errors and not page.stack, (page.errors, page.stack)
    return src, page
