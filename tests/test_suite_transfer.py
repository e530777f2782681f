"""bench/suite_transfer.py: mapping genomes between geometries by source location, and the
transfer run end to end on two tiny tunes (checkerboard on the plane and the sphere)."""
import json
import math
import sys
from pathlib import Path

import pytest

from helpers import CHECKER, copy_tune, tiny
from shd_cli import main as shd_main
from shd_lang.scene import Scene, compile_scene
from shd_tuner.genome import FAMILIES, Gene, GeneSpace

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))
import suite_transfer as st  # noqa: E402

GEOMS = ("plane", "sphere")
pytestmark = pytest.mark.xdist_group("suite_transfer")  # one worker: the two tunes of `suite`


def program(geometry: str):
    dag, binding = compile_scene(CHECKER, Scene(geometry))
    return dag, GeneSpace.of(dag, binding)


def test_mapping_carries_the_shaders_genes_and_fills_the_rest():
    (sdag, sspace), (ddag, dspace) = program("plane"), program("sphere")
    gm = st.GeneMap.between(sdag, sspace, ddag, dspace)
    # a genome with a different gene at neighbouring nodes, mostly gaussian
    genome = tuple(Gene("gaussian", "affine") if i % 3 else Gene("mc", "zero", 8)
                   for i in range(len(sspace)))
    genome = tuple(sspace.canonical(i, g) for i, g in enumerate(genome))
    mapped, fill = gm.apply(genome)
    used = {i for i in gm.source_index if i is not None}
    own = [genome[i] for i in range(len(genome)) if i not in used]  # the plane's own nodes
    assert own and fill == max(set(own), key=own.count) and len(mapped) == len(dspace)
    src_keys = st.location_keys(sdag, sspace)
    dst_keys = st.location_keys(ddag, dspace)
    shader = 0
    for j, (key, i) in enumerate(zip(dst_keys, gm.source_index)):
        if key[0] == "examples/checkerboard.shd":  # every node of the shader itself maps
            shader += 1
            assert i is not None
        if i is None:
            assert mapped[j] == dspace.canonical(j, fill)
        else:
            assert src_keys[i] == key and dspace.ops[j] == sspace.ops[i]
            assert mapped[j] == dspace.canonical(j, genome[i])
    assert shader > 5
    cov = gm.coverage()
    assert cov["genes"] == len(dspace) and cov["matched"] == gm.matched
    assert 0.0 < cov["value"] < 1.0 and cov["value"] == cov["matched"] / cov["genes"]
    m, n = cov["by_file"]["examples/checkerboard.shd"]
    assert m == n == shader
    assert cov["by_file"]["stdlib/geometry/sphere.shd"][0] == 0  # the geometry's own nodes
    # the other way round covers more: the plane program has fewer nodes of its own
    back = st.GeneMap.between(ddag, dspace, sdag, sspace).coverage()
    assert back["value"] > 0.3 and back["value"] > cov["value"]
    # the same program maps onto itself completely, gene for gene
    same = st.GeneMap.between(sdag, sspace, sdag, sspace)
    assert same.coverage()["value"] == 1.0 and same.apply(genome)[0] == genome


def test_default_gene():
    # unmatched target nodes take what the source did most on its own unmatched nodes
    assert st.default_gene((Gene("exact"),) * 3) == Gene("exact")
    g = (Gene("exact"), Gene("exact"), Gene("dorn"), Gene("mc", "zero", 4), Gene("mc", "zero", 16),
         Gene("mc", "zero", 16), Gene("gaussian", "sampled"))
    assert st.default_gene(g) == Gene("exact")  # all genes: exact twice, mc:16 twice, exact first
    assert st.default_gene(g, [2, 3, 4, 5]) == Gene("mc", "zero", 16)
    assert st.default_gene(g, [2, 6]) == Gene("dorn")  # a tie: the earlier family
    assert st.default_gene((Gene("dorn"), Gene("gaussian"))).family == FAMILIES[1]


def test_evenly_spaced_members():
    rows = [{"id": i} for i in range(10)]
    assert [r["id"] for r in st.evenly_spaced(rows, 3)] == [0, 4, 9]  # round(4.5) == 4
    assert st.evenly_spaced(rows, 0) == [] and st.evenly_spaced(rows, 20) == rows


def test_missing_or_empty_out_is_a_clear_error(tmp_path, capsys):
    assert st.main([str(tmp_path / "nope")]) == 2
    err = capsys.readouterr().err
    assert "error:" in err and "nope" in err and "Traceback" not in err
    assert st.main([str(tmp_path)]) == 2
    assert "nothing to transfer" in capsys.readouterr().err


@pytest.fixture(scope="module")
def suite(tiny_tune_master, tmp_path_factory):
    """A suite directory of two tiny tunes: the shared one on the plane, and one on the sphere
    (whose variants take the longest to compile: one generation of 4)."""
    out = tmp_path_factory.mktemp("suite")
    copy_tune(tiny_tune_master, out / "checkerboard-plane-none")
    rc = shd_main(["tune", CHECKER, "--scene", "sphere", *tiny(generations=1),
                   "-o", str(out / "checkerboard-sphere-none")])
    assert rc == 0
    return out


@pytest.fixture(scope="module")
def transferred(suite):
    assert st.main([str(suite)]) == 0
    return suite


def _lines(out: Path) -> dict:
    return {p.name: len(p.read_text().splitlines()) for p in (out / "transfer").glob("*.jsonl")}


@pytest.mark.gcc
def test_transfer_both_ways(transferred, capsys):
    for a, b in (("plane", "sphere"), ("sphere", "plane")):
        res = json.loads((transferred / "transfer" / f"checkerboard-{a}-none--to-{b}.json")
                         .read_text())
        assert res["source"]["combo"] == f"checkerboard_none@{a}"
        assert res["target"]["combo"] == f"checkerboard_none@{b}"
        cov = res["coverage"]
        assert 0.0 < cov["value"] < 1.0 and cov["value"] > (0.3 if b == "plane" else 0.2)
        src = json.loads((transferred / f"checkerboard-{a}-none" / "frontier.json").read_text())
        tgt = json.loads((transferred / f"checkerboard-{b}-none" / "frontier.json").read_text())
        labels = [r["label"] for r in res["rows"]]
        assert labels == [f"Ours* #{src['headline']['ours_star']}",
                          f"Dorn* #{src['headline']['dorn_star']}"]
        assert res["frame"]["repeats"] == 2 and res["frame"]["width"] == 40
        for row in res["rows"]:
            assert row["ok"], row["reason"]
            assert math.isfinite(row["error"]) and math.isfinite(row["transfer_error"])
            assert set(row["errors"]) == {"0.1", "0.4", "0.7"}
            assert row["ratio"] == pytest.approx(row["frame_ms"] / row["plain_frame_ms"])
            assert row["native_ours_star"]["id"] == tgt["headline"]["ours_star"]
            assert row["native_dorn_star"]["id"] == tgt["headline"]["dorn_star"]
            best = st.best_at_time(tgt["ours"], row["frame_ms"])
            assert row["native_best_error_at_time"] == (best and best["error"])
            assert len(row["genome"].split(",")) == cov["genes"]
        assert res["command"].startswith("python bench/suite_transfer.py")
        assert res["machine"]["cores"] and res["date"]


@pytest.mark.gcc
def test_rerun_measures_nothing_new(transferred, monkeypatch):
    before = _lines(transferred)
    assert set(before) == {"measured-checkerboard-plane-none.jsonl",
                           "measured-checkerboard-sphere-none.jsonl"}
    monkeypatch.setenv("SHD_FORBID_COMPILE", "1")  # any build would raise
    assert st.main([str(transferred)]) == 0
    assert _lines(transferred) == before


@pytest.mark.gcc
def test_members_and_filters(transferred, capsys):
    capsys.readouterr()
    assert st.main([str(transferred), "--from", "sphere", "--members", "1"]) == 0
    printed = capsys.readouterr().out
    assert "[1/" in printed and "→ plane" in printed and "→ sphere" not in printed
    res = json.loads((transferred / "transfer" / "checkerboard-sphere-none--to-plane.json")
                     .read_text())
    src = json.loads((transferred / "checkerboard-sphere-none" / "frontier.json").read_text())
    extra = [r["label"] for r in res["rows"][2:]]
    assert extra == [f"{s} #{r['id']}" for s in ("ours", "dorn")
                     for r in st.evenly_spaced([r for r in src[s]
                                                if r["id"] != src["headline"][f"{s}_star"]], 1)]
    assert all(r["ok"] for r in res["rows"])
