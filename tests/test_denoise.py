"""The optional denoiser (render/denoise.py) and where it is offered: `shd render --denoise`
and `shd tune --denoise`."""
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from helpers import CHECKER, TINY
from shd_cli import main

cv2 = pytest.importorskip("cv2")

from shd_render import denoise as D  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.parametrize("shape", [(64, 96, 3), (37, 53, 3), (31, 17)])
def test_the_pyramid_alone_reconstructs_the_image(shape):
    img = np.random.default_rng(1).random(shape)
    bands = D.pyramid(img)
    assert len(bands) == 3 and bands[0].shape == img.shape
    quarter = tuple(((n + 1) // 2 + 1) // 2 for n in shape[:2])
    assert bands[1].shape[:2] == tuple((n + 1) // 2 for n in shape[:2])
    assert bands[-1].shape[:2] == quarter
    assert np.abs(D.reconstruct(bands) - img).max() < 1e-12


def test_the_filter_changes_nothing_on_a_flat_image():
    img = np.full((40, 60, 3), 0.25)
    for levels in (1, 3, 6):
        assert np.abs(D.denoise(img, 10.0, 3.0, levels) - img).max() < 1e-12


def test_a_pyramid_deeper_than_the_image_stops_at_one_pixel():
    img = np.random.default_rng(2).random((5, 3))
    bands = D.pyramid(img, 6)
    assert len(bands) == 3 and bands[-1].shape == (2, 1)
    assert np.abs(D.reconstruct(bands) - img).max() < 1e-12
    assert D.denoise(np.repeat(img[..., None], 3, axis=2), 10.0, levels=6).shape == (5, 3, 3)


def test_settings_grid_labels_and_cache_keys():
    g = D.grid([10, 20], coarse=[3, 10], levels=[1, 3])
    # one level ignores the coarse strength: one setting per h there
    assert [s.slug() for s in g] == ["dn10L1", "dn20L1", "dn10c3L3", "dn20c3L3", "dn10", "dn20"]
    assert D.Setting(10.0).key() == "denoise h=10.0 coarse=10.0 levels=3"  # the old cache key
    assert D.Setting(10.0, 3.0, 1).key() == D.Setting(10.0, 10.0, 1).key()
    assert D.Setting(10.0, 3.0, 1).to_json() == {"h": 10.0, "h_coarse": None, "levels": 1}
    assert D.Setting(5.0, 3.0, 2).label() == "h=5, coarse 3, 2 levels"
    for bad in ((0.0,), (5.0, -1.0), (5.0, 10.0, 0), (5.0, 10.0, 7), (float("inf"),)):
        with pytest.raises(ValueError):
            D.Setting(*bad)


def _rings_frames(size=(120, 80)):
    from shd_lang.binding import Binding
    from shd_lang.compile import compile_file
    from shd_lang.variant import Choice, variant
    from shd_render.frame import Frame, STREAM_SS, render, stream_seed
    from shd_render.truth import ground_truth

    dag = compile_file(ROOT / "examples" / "rings.shd")
    frame = Frame(*size, 0.0, 1)
    pixels = Binding.pixels()
    ss = render(variant(dag, pixels, Choice.supersample(4), stream_seed(STREAM_SS, frame)),
                frame, "interp")
    truth = ground_truth(dag, pixels, frame, 256, "interp").image
    return np.clip(ss.image, 0, 1), np.clip(truth, 0, 1)


def test_denoising_lowers_the_error_of_a_supersampled_image():
    noisy, truth = _rings_frames()
    before = np.sqrt(np.mean((noisy - truth) ** 2))
    after = np.sqrt(np.mean((D.denoise(noisy, 30.0) - truth) ** 2))
    assert after < 0.6 * before, (before, after)  # measured: 0.152 -> 0.070
    one_level = np.sqrt(np.mean((D.denoise(noisy, 30.0, levels=1) - truth) ** 2))
    assert one_level < 0.8 * before, (before, one_level)


def test_grey_stays_grey_and_bad_values_are_handled():
    rng = np.random.default_rng(3)
    grey = np.repeat(rng.random((30, 40, 1)), 3, axis=2)
    grey[0, 0] = np.nan
    grey[1, 1] = 7.0
    out = D.denoise(grey, 8.0)
    assert np.isfinite(out).all() and out.min() >= 0 and out.max() <= 1
    assert np.array_equal(out[..., 0], out[..., 2])
    for h in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError):
            D.denoise(grey, h)


def test_timed_denoise_is_single_threaded_and_restores_the_threads():
    before = cv2.getNumThreads()
    out, seconds = D.timed_denoise(np.full((20, 30, 3), 0.5), 5.0, repeats=2)
    assert seconds > 0 and out.shape == (20, 30, 3) and cv2.getNumThreads() == before


def test_render_denoise(tmp_path, capsys):
    out = tmp_path / "dn.png"
    rc = main(["render", str(ROOT / "examples" / "rings.shd"), "--size", "48x32",
               "--supersample", "4", "--denoise", "12", "--backend", "interp", "-o", str(out)])
    assert rc == 0 and out.is_file()
    assert "denoised (h=12, coarse 10, 3 levels;" in capsys.readouterr().out
    rc = main(["render", str(ROOT / "examples" / "rings.shd"), "--size", "48x32",
               "--supersample", "4", "--denoise", "12", "--denoise-levels", "1",
               "--backend", "interp", "-o", str(out)])
    assert rc == 0 and "denoised (h=12, 1 level;" in capsys.readouterr().out


@pytest.mark.parametrize("args, message", [
    (["--denoise", "0"], "--denoise strengths must be > 0"),
    (["--denoise", "nan"], "--denoise strengths must be > 0"),
    (["--denoise", "x"], "--denoise 'x': expected strengths"),
    (["--denoise", "5,10"], "--denoise takes one strength here"),
    (["--denoise", "5", "--denoise-coarse", "0"], "--denoise-coarse strengths must be > 0"),
    (["--denoise", "5", "--denoise-levels", "9"], "--denoise-levels must be from 1 to 6"),
    (["--denoise", "5", "--denoise-levels", "1.5"], "--denoise-levels '1.5': expected whole"),
    (["--denoise-levels", "1"], "--denoise-levels needs --denoise"),
    (["--denoise", "5", "--ground-truth"], "not to --ground-truth"),
])
def test_render_denoise_mistakes(tmp_path, capsys, args, message):
    out = tmp_path / "x.png"
    rc = main(["render", str(ROOT / "examples" / "rings.shd"), "--size", "8x8", *args,
               "-o", str(out)])
    assert rc == 2 and message in capsys.readouterr().err and not out.exists()


def test_a_clear_message_without_the_extra(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "cv2", None)  # `import cv2` now raises ImportError
    assert not D.available()
    with pytest.raises(D.DenoiseUnavailable, match=r"pip install 'shd-smooth\[denoise\]'"):
        D.denoise(np.zeros((8, 8, 3)), 5.0)
    out = tmp_path / "x.png"
    rc = main(["render", str(ROOT / "examples" / "rings.shd"), "--size", "8x8",
               "--supersample", "2", "--denoise", "5", "-o", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and "needs OpenCV: pip install 'shd-smooth[denoise]'" in err
    assert not out.exists() and "Traceback" not in err
    rc = main(["tune", str(ROOT / "examples" / "checkerboard.shd"), "--denoise", "5",
               "-o", str(tmp_path / "t")])
    assert rc == 1 and "needs OpenCV" in capsys.readouterr().err
    assert not (tmp_path / "t").exists()


@pytest.mark.gcc
def test_tune_offers_denoised_copies_of_monte_carlo_variants(tiny_tune, capsys):
    checker, first = CHECKER, tiny_tune
    plain = json.loads((first / "frontier.json").read_text())
    mc_rows = [r for r in plain["ours"] if r["genes"].get("mc")]
    assert mc_rows, "the tiny tune's frontier has no Monte-Carlo variant to denoise"
    archive = (first / "archive.jsonl").read_text()
    rc = main(["tune", checker, "--scene", "plane", *TINY, "--no-search", "--denoise", "5,15",
               "--denoise-levels", "1,3", "--denoise-coarse", "4", "-o", str(first)])
    assert rc == 0
    assert (first / "archive.jsonl").read_text() == archive  # nothing searched
    data = json.loads((first / "frontier.json").read_text())
    bases = [d["base_id"] for d in data["denoised"]]
    assert {r["id"] for r in mc_rows} <= set(bases)  # every Monte-Carlo member of the
    assert all(bases.count(b) == 4 for b in bases)  # tuning frontier, at each setting
    assert sorted({d["h"] for d in data["denoised"]}) == [5.0, 15.0]
    assert sorted({(d["levels"], d["h_coarse"]) for d in data["denoised"]},
                  key=str) == [(1, None), (3, 4.0)]
    ids = [d["id"] for d in data["denoised"]]
    assert len(set(ids)) == len(ids) and f"{bases[0]}+dn5c4L3" in ids
    for d in data["denoised"]:
        assert d["frame_ms"] == pytest.approx(d["base_frame_ms"] + d["denoise_ms"])
        assert d["denoise_ms"] > 0 and d["error"] > 0
    kept = [r for r in data["ours"] if "denoise" in r]
    for r in kept:  # a denoised variant on the frontier has its image and its schedule
        assert (first / r["image"]).is_file() and (first / r["schedule"]).is_file()
    cache = (first / "measured.jsonl").read_text()
    assert "denoise h=5.0 coarse=4.0 levels=3" in cache and "coarse=10.0 levels=1" in cache
    # measured again with one of the same settings: reused from the cache, nothing added
    n_lines = len(cache.splitlines())
    rc = main(["tune", checker, "--scene", "plane", *TINY, "--no-search", "--denoise", "5",
               "--denoise-levels", "1", "-o", str(first)])
    assert rc == 0 and len((first / "measured.jsonl").read_text().splitlines()) == n_lines
    again = json.loads((first / "frontier.json").read_text())["denoised"]
    old = {d["id"]: d for d in data["denoised"]}
    assert again and all(d["error"] == old[d["id"]]["error"] for d in again)


def test_tune_no_search_needs_an_existing_tune(tmp_path, capsys):
    rc = main(["tune", str(ROOT / "examples" / "checkerboard.shd"), "--no-search",
               "-o", str(tmp_path / "new")])
    assert rc == 1 and "holds none yet" in capsys.readouterr().err


def test_the_suite_comparison_reads_before_and_after():
    sys.path.insert(0, str(ROOT / "bench"))
    import denoise_suite as DS
    from suite_common import Combo

    ss = [{"ok": True, "samples": n, "frame_ms": 10.0 * n, "error": 0.2 / n ** 0.5}
          for n in (2, 4, 8, 16, 32)]
    mc = {"ok": True, "id": 7, "frame_ms": 80.0, "error": 0.072, "genes": {"mc": 3}}
    before = {"supersampling": ss, "dorn": [], "ours": [
        {"ok": True, "id": 1, "frame_ms": 5.0, "error": 0.15, "genes": {"gaussian": 4}}, mc]}
    dn = {**mc, "id": "7+dn30", "frame_ms": 90.0, "error": 0.05, "denoise": {"h": 30.0}}
    after = {**before, "ours": before["ours"] + [dn], "denoised": [
        {"id": "7+dn30", "base_id": 7, "h": 30.0, "denoise_ms": 10.0, "frame_ms": 90.0,
         "error": 0.05, "base_frame_ms": 80.0, "base_error": 0.072},
        {"id": "7+dn10", "base_id": 7, "h": 10.0, "denoise_ms": 10.0, "frame_ms": 90.0,
         "error": 0.07, "base_frame_ms": 80.0, "base_error": 0.072}]}
    assert DS.uses_mc(before) and not DS.uses_mc({"ours": [before["ours"][0]]})
    r = DS.compare(Combo("checkerboard", "bumps", "plane"), before, after)
    assert r["mc_variants"] == 1 and r["candidates"] == 2 and r["on_frontier"] == 1
    assert r["variants"] == [{"id": 7, "ms": 80.0, "error": 0.072, "h": 30.0,
                              "setting": "h 30, coarse 10, 3 levels", "dn_ms": 90.0,
                              "dn_error": 0.05}]
    assert [round(v["ratio"], 3) for v in r["settings"]["h 10, coarse 10, 3 levels"]] == [0.972]
    # SS8 (80 ms, 0.0707): without denoising nothing of ours reaches its error; with it the
    # denoised copy (0.05, between SS8 and SS16: 0.05 = SS16's error, 160 ms) does
    assert r["speedup"]["8"]["without"] is None
    assert r["speedup"]["8"]["with"] == pytest.approx(160.0 / 90.0)
    text = DS.summary([r], ["provenance line"])
    assert "| checkerboard_bumps@plane | 1 | 1 of 2 | 0.0720 → 0.0500 |" in text
    assert ("| checkerboard_bumps@plane | #7 | 80.0, 0.0720 | h 30, coarse 10, 3 levels | "
            "90.0, 0.0500 | 0.69 |") in text
    assert "| h 30, coarse 10, 3 levels | 1 | 0.694 | 0.694 | 0.694 | 1 | 10 |" in text
