"""The tuning report: rule-usage shares (the paper's Table 2), and report.html from a hand-made
frontier.json where it needs neither images nor a plot (test_tune_report_images.py has the
rest). No gcc, no rendering."""
import json
import re

import pytest

from report_pages import block_matplotlib, fake_frontier, parse
from shd_lang.diagnostics import InputError
from shd_tuner.plot import plot_time_error
from shd_tuner.report import write_report
from shd_tuner.rule_usage import rule_usage, usage_table_html, usage_table_markdown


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
# The plot and the report without their extras

def test_plot_without_matplotlib_is_an_input_error(tmp_path, monkeypatch):
    block_matplotlib(monkeypatch)
    out = tmp_path / "time_error.png"
    with pytest.raises(InputError, match=r"needs matplotlib: pip install 'shd-smooth\[plot\]'"):
        plot_time_error(fake_frontier(), out)
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []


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


def test_the_search_table_says_how_far_each_search_got(tmp_path):
    (tmp_path / "frontier.json").write_text(json.dumps(fake_frontier()))
    _, page = parse(write_report(tmp_path))
    rows = {r[0]: r[1:4] for r in page.table("search")[1:]}
    assert rows["ours (all rules)"] == ["40", "23 (20 + 3 extra)", "800"]
    assert rows["Dorn et al. 2015 {exact, dorn}"] == ["40", "4 of 20, stopped by the budget",
                                                      "160"]


def test_report_long_genome_is_folded_not_dropped(tmp_path):
    data = fake_frontier()
    genome = " ".join(f"{i}:gaussian/zero" for i in range(400)) + " END"
    data["failures"] = [{"search": "ours", "id": 1, "reason": "runtime error", "genome": genome}]
    (tmp_path / "frontier.json").write_text(json.dumps(data))
    src, page = parse(write_report(tmp_path))
    assert "details" in page.tags and genome in "".join(page.text)


def test_report_bad_directories(tmp_path):
    with pytest.raises(InputError, match="no frontier.json"):
        write_report(tmp_path)
    (tmp_path / "frontier.json").write_text("{not json")
    with pytest.raises(InputError, match="not valid JSON"):
        write_report(tmp_path)
    (tmp_path / "frontier.json").write_text(json.dumps({"version": 99}))
    with pytest.raises(InputError, match="unsupported frontier.json version 99"):
        write_report(tmp_path)
