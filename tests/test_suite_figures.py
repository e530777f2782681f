"""bench/suite_figures.py on copies of the two committed tune results (results/tune/): every
figure is written and decodes, missing variants and images give a strip anyway, bad input
exits with 2 and a message. No gcc, no rendering; a few seconds."""
import json
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest
from matplotlib.image import imread

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))

import suite_figures  # noqa: E402
import suite_metrics  # noqa: E402
from suite_common import Combo  # noqa: E402

TUNE = ROOT / "results" / "tune"
CHECKER = "checkerboard-plane-none"
BRICKS = "bricks-plane-none"
# What the figures read: no archive, schedules or report.
SKIP = shutil.ignore_patterns("archive.jsonl", "schedules", "report.html", "rule_usage.*",
                              "tune.json")


def copy_result(slug: str, out: Path, name: str | None = None) -> Path:
    dest = out / (name or slug)
    shutil.copytree(TUNE / slug, dest, ignore=SKIP)
    return dest


def decode(path: Path) -> np.ndarray:
    img = imread(path)
    assert img.ndim == 3 and img.shape[2] in (3, 4), path
    return img


def grey_share(img: np.ndarray) -> float:
    """The share of pixels painted the "not available" grey."""
    grey = float(suite_figures.NA_GREY)
    rgb = img[:, :, :3] / 255.0 if img.dtype == np.uint8 else img[:, :, :3]  # JPEG: bytes
    return float(np.all(np.abs(rgb - grey) < 4 / 255, axis=2).mean())


@pytest.fixture(scope="module")
def suite(tmp_path_factory):
    """Both results, in two OUTs (merged), drawn once."""
    base = tmp_path_factory.mktemp("suite")
    out1, out2, dest = base / "out1", base / "out2", base / "figures"
    copy_result(CHECKER, out1)
    copy_result(BRICKS, out2)
    capture = _Capture()
    with capture:
        rc = suite_figures.main([str(out1), str(out2), "-o", str(dest)])
    return rc, dest, capture.out


class _Capture:
    """stdout of a block (capsys is function-scoped, the fixture is not)."""
    def __enter__(self):
        import io
        self._old, sys.stdout = sys.stdout, io.StringIO()
        return self

    def __exit__(self, *exc):
        self.out = sys.stdout.getvalue()
        sys.stdout = self._old


EXPECTED = [f"strips/{BRICKS}.jpg", f"strips/{CHECKER}.jpg", "overview.png", "speedups.png",
            f"plots/{BRICKS}.png", f"plots/{CHECKER}.png"]


def test_every_figure_is_written_and_reported(suite):
    rc, dest, out = suite
    assert rc == 0
    for rel in EXPECTED:
        assert (dest / rel).is_file(), rel
    lines = out.strip().splitlines()
    assert len(lines) == len(EXPECTED)
    assert sorted(Path(line.split(" ", 1)[1]) for line in lines) == \
        sorted(dest / rel for rel in EXPECTED)
    leftovers = [p for p in dest.rglob("*") if p.name.startswith(".") or p.suffix == ".tmp"]
    assert leftovers == []


def test_strips_decode_at_about_1500_px(suite):
    _, dest, _ = suite
    for slug in (BRICKS, CHECKER):
        img = decode(dest / "strips" / f"{slug}.jpg")
        h, w = img.shape[:2]
        assert 1400 <= w <= 1600 and 350 <= h <= 800, (slug, img.shape)
        assert grey_share(img) < 0.02          # every panel is there: no grey cells
        assert (dest / "strips" / f"{slug}.jpg").stat().st_size < 400_000


def test_overview_and_speedups_decode(suite):
    _, dest, _ = suite
    for name in ("overview.png", "speedups.png"):
        h, w = decode(dest / name).shape[:2]
        assert w >= 500 and h >= 250, (name, w, h)


def test_plots_are_copies_of_time_error(suite):
    _, dest, _ = suite
    for slug in (BRICKS, CHECKER):
        assert (dest / "plots" / f"{slug}.png").read_bytes() == \
            (TUNE / slug / "time_error.png").read_bytes()


def test_missing_dorn_image_still_gives_a_strip(tmp_path):
    out, dest = tmp_path / "out", tmp_path / "figures"
    d = copy_result(BRICKS, out)
    data = json.loads((d / "frontier.json").read_text())
    (d / suite_metrics.dorn_star(data)["image"]).unlink()
    strip = dest / "strips" / f"{BRICKS}.jpg"
    strip.parent.mkdir(parents=True)
    strip.write_bytes(b"an old, broken figure")        # replaced, not appended to
    assert suite_figures.main([str(out), "-o", str(dest)]) == 0
    img = decode(strip)
    assert img.shape[1] >= 1400
    assert grey_share(img) > 0.08                     # the Dorn* image and heat map cells


def test_missing_out_exits_2_with_a_message(tmp_path, capsys):
    missing = tmp_path / "nowhere"
    assert suite_figures.main([str(missing), "-o", str(tmp_path / "figures")]) == 2
    err = capsys.readouterr().err
    assert "nowhere" in err and "does not exist" in err and "Traceback" not in err
    assert not (tmp_path / "figures").exists()


def test_no_finished_combination_exits_2(tmp_path, capsys):
    (tmp_path / "empty" / "bricks-plane-none").mkdir(parents=True)   # started, not finished
    assert suite_figures.main([str(tmp_path / "empty"), "-o", str(tmp_path / "f")]) == 2
    assert "no finished combination" in capsys.readouterr().err


def test_result_dir_found_when_not_named_by_slug(tmp_path):
    out = tmp_path / "out"
    (out / "my-run").mkdir(parents=True)
    shutil.copy(TUNE / BRICKS / "frontier.json", out / "my-run" / "frontier.json")
    [res] = suite_figures.load_results([out])
    assert res.combo == Combo("bricks", "none", "plane")
    assert res.path == out / "my-run"


def test_error_map_and_shared_scale():
    a = np.zeros((4, 6, 3))
    b = a.copy()
    b[0, 0] = (0.3, 0.6, 0.9)
    emap = suite_figures.error_map(b, a)
    assert emap.shape == (4, 6) and emap[0, 0] == pytest.approx(0.6) and emap[1:].max() == 0
    assert suite_figures.error_map(a, np.zeros((4, 5, 3))) is None
    assert suite_figures.error_map(None, a) is None
    assert suite_figures.shared_scale([None, emap, emap * 0.5]) == \
        pytest.approx(np.percentile(emap, suite_figures.HEAT_PERCENTILE))
    assert suite_figures.shared_scale([None]) > 0


def test_speedups_with_a_missing_value(tmp_path):
    data = json.loads((TUNE / BRICKS / "frontier.json").read_text())
    ss16 = next(r["error"] for r in data["supersampling"] if r["samples"] == 16)
    data["ours"] = [r for r in data["ours"] if r["error"] > ss16]     # none reaches SS16
    values = suite_figures.speedup_values(data)
    assert values[16] == (None, False) and values[4][0] > 1
    res = suite_figures.Result(Combo("bricks", "none", "plane"), data, tmp_path)
    path = tmp_path / "speedups.png"
    suite_figures.save_figure(suite_figures.speedups_figure([res]), path)
    assert decode(path).shape[1] >= 500
