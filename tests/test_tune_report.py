"""The tuning report: rule-usage shares (the paper's Table 2), the time–error plot (Figure 6)
and report.html, from a hand-made frontier.json. No gcc, no rendering."""
import builtins
import json
import re
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from shd_lang.diagnostics import InputError
from shd_tuner.plot import plot_time_error
from shd_tuner.report import write_report
from shd_tuner.rule_usage import rule_usage, usage_table_html, usage_table_markdown

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
TIMES = (0.1, 0.4, 0.7)
XSS = "<script>alert('x')</script>"


# ---------------------------------------------------------------------------------------------
# rule_usage on a hand-made frontier

def variant(label, frame_ms, exact, dorn, gaussian, mc, zero=0, affine=0, sampled=0):
    return {"label": label, "frame_ms": frame_ms,
            "genes": {"exact": exact, "dorn": dorn, "gaussian": gaussian, "mc": mc},
            "rho": {"zero": zero, "affine": affine, "sampled": sampled}}


A = variant("A", 10.0, exact=6, dorn=2, gaussian=2, mc=0, zero=3, affine=1)
B = variant("B", 40.0, exact=1, dorn=1, gaussian=4, mc=4, zero=2, sampled=2)
C = variant("C", 20.0, exact=2, dorn=0, gaussian=6, mc=2, zero=1, affine=1)
D = variant("D", 80.0, exact=0, dorn=0, gaussian=5, mc=15)


def approx(d):
    return {k: pytest.approx(v, abs=1e-12) for k, v in d.items()}


def test_rule_usage_hand_example_even_count_takes_the_lower_median():
    u = rule_usage([B, D, A, C])  # by time: A 10, C 20, B 40, D 80
    # pooled: exact 9, dorn 3, gaussian 17, mc 21 of 50 nodes
    assert u["whole"] == approx({"dorn": 0.06, "gaussian": 0.34, "mc": 0.42, "exact": 0.18})
    assert u["fastest"] == approx({"dorn": 0.2, "gaussian": 0.2, "mc": 0.0, "exact": 0.6})
    # four variants: the lower median is the 2nd fastest (C), not the 3rd (B)
    assert u["median"] == approx({"dorn": 0.0, "gaussian": 0.6, "mc": 0.2, "exact": 0.2})
    assert u["slowest"] == approx({"dorn": 0.0, "gaussian": 0.25, "mc": 0.75, "exact": 0.0})
    # ρ pooled: zero 6, affine 2, sampled 2 of 10
    assert u["rho"] == approx({"zero": 0.6, "affine": 0.2, "sampled": 0.2})
    assert u["picked"] == {"fastest": "A", "median": "C", "slowest": "D"}
    assert u["count"] == 4
    for row in ("whole", "fastest", "median", "slowest", "rho"):
        assert sum(u[row].values()) == pytest.approx(1.0)


def test_rule_usage_odd_count_ties_and_untimed_variants():
    assert rule_usage([B, A, C])["picked"] == {"fastest": "A", "median": "C", "slowest": "B"}
    # equal times keep the given order; an untimed variant counts only in the pooled row
    a2 = dict(A, label="A2")
    untimed = variant("U", None, exact=0, dorn=10, gaussian=0, mc=0)
    u = rule_usage([a2, A, untimed])
    assert u["picked"] == {"fastest": "A2", "median": "A2", "slowest": "A"}
    assert u["whole"] == approx({"dorn": 14 / 30, "gaussian": 4 / 30, "mc": 0.0,
                                 "exact": 12 / 30})


def test_rule_usage_all_zero_and_empty():
    zero = variant("Z", 5.0, 0, 0, 0, 0)
    u = rule_usage([zero])
    for row in ("whole", "fastest", "median", "slowest"):
        assert u[row] == {"dorn": 0.0, "gaussian": 0.0, "mc": 0.0, "exact": 0.0}
    assert u["rho"] == {"zero": 0.0, "affine": 0.0, "sampled": 0.0}
    e = rule_usage([])
    assert e["whole"] == {"dorn": 0.0, "gaussian": 0.0, "mc": 0.0, "exact": 0.0}
    assert e["picked"] == {"fastest": None, "median": None, "slowest": None}
    assert e["count"] == 0
    # a row with nothing in it is a dash, not 0%
    assert "| whole frontier (pooled) | — | — | — | — |" in usage_table_markdown(e)


def test_usage_tables_in_the_papers_column_order():
    u = rule_usage([B, D, A, C])
    md = usage_table_markdown(u)
    lines = md.splitlines()
    assert lines[0] == "| | Dorn | adaptive Gaussian | Monte Carlo | none |"
    assert "| whole frontier (pooled) | 6% | 34% | 42% | 18% |" in lines
    assert "| fastest variant (A) | 20% | 20% | 0% | 60% |" in lines
    assert "| median variant (C) | 0% | 60% | 20% | 20% |" in lines
    assert "| slowest variant (D) | 0% | 25% | 75% | 0% |" in lines
    assert "| nodes where ρ matters (pooled) | 60% | 20% | 20% |" in lines  # zero, sampled, affine
    h = usage_table_html(u)
    heads = re.findall(r"<th>([^<]*)</th>", h)
    assert heads[:5] == ["", "Dorn", "adaptive Gaussian", "Monte Carlo", "none"]
    assert "<td>34%</td>" in h and "<td>75%</td>" in h
    # whole-number percentages, halves up
    odd = variant("O", 1.0, exact=7, dorn=1, gaussian=0, mc=0)  # 87.5% / 12.5%
    assert "| whole frontier (pooled) | 13% | 0% | 0% | 88% |" in usage_table_markdown(
        rule_usage([odd]))


# ---------------------------------------------------------------------------------------------
# A realistic fake result directory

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
        "search": {"ours": {"evaluated": 800, "unique": 640, "failures": 3, "generations": 20,
                            "wall_seconds": 512.3},
                   "dorn": {"evaluated": 800, "unique": 410, "failures": 0, "generations": 20,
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


@pytest.fixture
def result_dir(tmp_path):
    data = fake_frontier()
    (tmp_path / "frontier.json").write_text(json.dumps(data, indent=1))
    try:
        from shd_render.images import write_image
        rng = np.random.default_rng(0)
        for rel in all_images(data):
            write_image(tmp_path / rel, rng.random((8, 12, 3)))
    except (ImportError, InputError):
        pass  # without OpenImageIO: the report shows placeholders; image checks are skipped
    for v in data["ours"] + data["dorn"]:
        p = tmp_path / v["schedule"]
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text("{}")
    return tmp_path


def block_matplotlib(monkeypatch):
    real = builtins.__import__

    def fake(name, *args, **kwargs):
        if name == "matplotlib" or name.startswith("matplotlib."):
            raise ImportError(f"No module named {name!r}")
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", fake)


# ---------------------------------------------------------------------------------------------
# The plot

def test_plot_is_a_png_written_atomically(tmp_path):
    pytest.importorskip("matplotlib")
    out = tmp_path / "plot" / "time_error.png"
    plot_time_error(fake_frontier(), out)
    assert out.read_bytes()[:8] == PNG_MAGIC
    assert [p.name for p in out.parent.iterdir()] == ["time_error.png"]  # no temp file left


def test_plot_with_nothing_measured(tmp_path):
    pytest.importorskip("matplotlib")
    data = fake_frontier()
    data["plain"] = measured("plain", None, None, ok=False, reason="build error")
    data["ours"], data["dorn"], data["supersampling"] = [], [], []
    out = tmp_path / "empty.png"
    plot_time_error(data, out)
    assert out.read_bytes()[:8] == PNG_MAGIC


def test_plot_without_matplotlib_is_an_input_error(tmp_path, monkeypatch):
    block_matplotlib(monkeypatch)
    out = tmp_path / "time_error.png"
    with pytest.raises(InputError, match=r"needs matplotlib: pip install 'shd-smooth\[plot\]'"):
        plot_time_error(fake_frontier(), out)
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------------------------------------
# The report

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


def test_report_contents(result_dir):
    data = fake_frontier()
    out = write_report(result_dir)
    assert out == result_dir / "report.html"
    src, page = parse(out)
    text = "".join(page.text)

    # every variant, every failure reason (escaped), nothing external, no script
    for v in [data["plain"], *data["supersampling"], *data["ours"], *data["dorn"]]:
        assert v["label"] in text
    assert "runtime error: signal 11 (SIGSEGV)" in text
    assert "timed out after 480 s" in text  # a failed re-measurement is a failure too
    assert XSS not in src and "<script" not in src
    assert "build error: &lt;script&gt;alert(&#x27;x&#x27;)&lt;/script&gt; &amp; co" in src
    assert f"build error: {XSS} & co" in text
    assert "Fake CPU &lt;X&gt; @ 3.0GHz &amp; friends" in src
    assert "script" not in page.tags and "link" not in page.tags

    # images and schedules by relative path, and they resolve inside the directory
    links = [s for s in page.srcs + page.hrefs]
    assert "time_error.png" in page.srcs
    for s in links:
        assert "://" not in s and not s.startswith("/"), s
        assert (result_dir / s).is_file(), s
    if (result_dir / "images/plain.png").is_file():
        # truth, plain, the three stars, and every frontier variant
        shown = [data["truth_images"]["0.4"], data["plain"]["image"], "images/ss8.png"]
        shown += [v["image"] for v in data["ours"] + data["dorn"]]
        assert sorted(page.srcs) == sorted(shown + ["time_error.png"])
        assert page.srcs[:6] == ["time_error.png", "images/truth-t0.4.png", "images/plain.png",
                                 "images/ours-12.png", "images/dorn-40.png", "images/ss8.png"]
    assert "schedules/ours-12.json" in page.hrefs and "schedules/dorn-40.json" in page.hrefs

    # nulls are dashes
    assert "None" not in text and not re.search(r"\bnull\b", text)
    assert "nan" not in text.lower().replace("nan count", "")
    rows = {r[0]: r for r in page.table("variants")[1:]}
    head = page.table("variants")[0]
    assert head[:4] == ["label", "frame ms (1 thread)", "frame ms (2 threads)", "ratio to plain"]
    assert head[4:7] == ["error t = 0.1", "error t = 0.4", "error t = 0.7"]
    r31 = rows["ours #31"]
    assert r31[head.index("transfer error (path 2)")] == "—"
    assert r31[head.index("mean error")] == "0.0360"
    ss32 = next(r for k, r in rows.items() if k.startswith("SS32"))
    assert ss32[1:4] == ["—", "—", "—"] and ss32[head.index("mean error")] == "—"
    assert rows["ours #12"][head.index("ratio to plain")] == "3.41 (3x)"
    assert rows["plain"][head.index("ratio to plain")] == "1.00 (1x)"
    assert rows["ours #27"][head.index("NaN count")] == "3"
    assert rows["ours #12"][head.index("schedule")] == "JSON"
    assert rows["plain"][head.index("schedule")] == "—"
    order = [r[0].split(" (")[0] for r in page.table("variants")[1:]]
    assert order == ["plain", "SS2", "SS4", "SS8", "SS16", "SS32",
                     "ours #3", "ours #12", "ours #27", "ours #31", "dorn #5", "dorn #40"]

    # headline rows and speed-ups are displayed as given
    hl = {r[0]: r for r in page.table("headline")[1:]}
    assert hl["Ours*"][1] == "ours #12" and hl["Dorn*"][1] == "dorn #40"
    assert hl["SS*"][1] == "SS8"
    sp = {r[0]: r[-1] for r in page.table("speedups")[1:]}
    assert sp == {"2": "1.4×", "4": "2.6×", "8": "11.2×", "16": "—", "32": "—"}

    # header and search statistics
    assert "480 × 320" in text and "abc1234" in text and "-std=c11 -O2" in text
    assert data["command"] in text
    search = {r[0]: r for r in page.table("search")[1:]}
    assert search["ours (all rules)"][1:] == ["800", "640", "3", "20", "8 min 32 s", "93.7"]

    # failures: the search failures and the failed re-measurement
    failures = page.table("failures")[1:]
    assert [(r[0], r[1]) for r in failures] == [("ours", "17"), ("dorn", "9"),
                                                ("supersampling", "SS32")]

    # rule usage: the files and the tables
    usage = json.loads((result_dir / "rule_usage.json").read_text())
    assert set(usage) == {"ours", "dorn"}
    assert usage["ours"]["picked"] == {"fastest": "ours #3", "median": "ours #12",
                                       "slowest": "ours #31"}
    assert usage["dorn"]["whole"]["gaussian"] == 0.0 and usage["dorn"]["whole"]["mc"] == 0.0
    assert usage["ours"]["star"] == pytest.approx(
        {"dorn": 0.15, "gaussian": 0.5, "mc": 0.15, "exact": 0.2})
    assert "| Ours* (ours #12) | 15% | 50% | 15% | 20% |" in (
        result_dir / "rule_usage.md").read_text()
    usage_rows = [r for c, rows in page.tables if c == "usage" for r in rows]
    assert ["Ours* (ours #12)", "15%", "50%", "15%", "20%"] in usage_rows

    assert (result_dir / "time_error.png").read_bytes()[:8] == PNG_MAGIC
    assert not [p for p in result_dir.iterdir() if p.name.startswith(".shd-")]


def test_report_failures_none_and_missing_images(tmp_path):
    data = fake_frontier()
    data["failures"] = []
    data["supersampling"] = [v for v in data["supersampling"] if v["ok"]]
    data["headline"] = {"ours_star": None, "dorn_star": None, "ss_star": None, "speedups": {}}
    (tmp_path / "frontier.json").write_text(json.dumps(data))
    _, page = parse(write_report(tmp_path))
    text = "".join(page.text)
    assert re.search(r"Failures\s*none", text)
    assert not any("(failed:" in r[0] for r in page.table("variants")[1:])
    assert "missing: images/plain.png" in text  # never a broken <img>
    assert [s for s in page.srcs if s != "time_error.png"] == []
    hl = {r[0]: r for r in page.table("headline")[1:]}
    assert hl["Ours*"][1:6] == ["none", "—", "—", "—", "—"]


def test_report_long_genome_is_folded_not_dropped(tmp_path):
    data = fake_frontier()
    genome = " ".join(f"{i}:gaussian/zero" for i in range(400)) + " END"
    data["failures"] = [{"search": "ours", "id": 1, "reason": "runtime error", "genome": genome}]
    (tmp_path / "frontier.json").write_text(json.dumps(data))
    src, page = parse(write_report(tmp_path))
    assert "details" in page.tags and genome in "".join(page.text)


def test_report_without_matplotlib_still_written(result_dir, monkeypatch):
    block_matplotlib(monkeypatch)
    src, page = parse(write_report(result_dir))
    assert "no plot: the time–error plot needs matplotlib" in "".join(page.text)
    assert "time_error.png" not in page.srcs
    assert (result_dir / "rule_usage.json").is_file()


def test_report_bad_directories(tmp_path):
    with pytest.raises(InputError, match="no frontier.json"):
        write_report(tmp_path)
    (tmp_path / "frontier.json").write_text("{not json")
    with pytest.raises(InputError, match="not valid JSON"):
        write_report(tmp_path)
    (tmp_path / "frontier.json").write_text(json.dumps({"version": 99}))
    with pytest.raises(InputError, match="unsupported frontier.json version 99"):
        write_report(tmp_path)
