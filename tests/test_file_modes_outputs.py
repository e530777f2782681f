"""The modes of what renders and tunes write (images, the ground-truth cache, built libraries,
a tune's every file), and a failed image write: these need the images extra (OpenImageIO)
and, for the tune's plot, the plot extra (matplotlib). See test_file_modes.py."""
from pathlib import Path

import pytest

pytest.importorskip("OpenImageIO")
pytest.importorskip("matplotlib")

from helpers import CHECKER, mode, shd, temporaries, umask  # noqa: E402
from shd_lang.fileio import FILE_MODE  # noqa: E402

PIXEL = "float main(float x, float y) { return fract(x * 0.1) + 0.0 * y; }\n"
UMASKS = [0o022, 0o027]


@pytest.mark.parametrize("mask", UMASKS, ids=oct)
@pytest.mark.parametrize("suffix", [".png", ".exr"])
def test_rendered_images(tmp_path, capsys, mask, suffix):
    prog = tmp_path / "p.shd"
    prog.write_text(PIXEL)
    out = tmp_path / "img" / f"x{suffix}"
    with umask(mask):
        code, _, err = shd(capsys, "render", prog, "--backend", "interp", "--size", "8x6",
                        "-o", out)
    assert code == 0, err
    assert mode(out) == FILE_MODE & ~mask
    assert temporaries(tmp_path) == []


@pytest.mark.gcc
def test_ground_truth_cache_and_built_library(tmp_path, capsys, monkeypatch):
    """The .npy ground truth and the shared library, in a fresh cache under umask 027."""
    cache = tmp_path / "cache"
    monkeypatch.setenv("SHD_CACHE_DIR", str(cache))
    prog = tmp_path / "p.shd"
    prog.write_text(PIXEL)
    with umask(0o027):
        code, _, err = shd(capsys, "render", prog, "--ground-truth", "--samples", "4",
                        "--size", "8x6", "-o", tmp_path / "gt.png")
    assert code == 0, err
    npys = list((cache / "truth").glob("*.npy"))
    libs = list(cache.glob("shd-*.so"))
    assert len(npys) == 1 and libs
    assert mode(npys[0]) == 0o640
    assert all(mode(lib) == 0o750 for lib in libs)
    assert mode(tmp_path / "gt.png") == 0o640
    assert temporaries(tmp_path) == []


def test_a_failed_image_write_keeps_the_old_image(tmp_path, capsys, monkeypatch):
    """OpenImageIO fails after writing part of the file: exit 1, the old image untouched."""
    import shd_render.images as images

    real = images._oiio()

    class Output:
        def open(self, name, spec):
            self.name = name
            return True

        def write_image(self, data):
            Path(self.name).write_bytes(b"\x89PNG half")
            return True

        def close(self):
            return False

    class FailingOIIO:
        UINT8, FLOAT, ImageSpec = real.UINT8, real.FLOAT, real.ImageSpec
        ImageOutput = type("ImageOutput", (), {"create": staticmethod(lambda name: Output())})

        @staticmethod
        def geterror():
            return "No space left on device"

    prog = tmp_path / "p.shd"
    prog.write_text(PIXEL)
    out = tmp_path / "x.png"
    out.write_bytes(b"the old image")
    monkeypatch.setattr(images, "_oiio", lambda: FailingOIIO)
    code, _, err = shd(capsys, "render", prog, "--backend", "interp", "--size", "8x6", "-o", out)
    assert code == 1 and "No space left" in err and "Traceback" not in err
    assert out.read_bytes() == b"the old image"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.shd", "x.png"]


@pytest.mark.gcc
def test_every_file_of_a_tune(tmp_path, capsys):
    """Under umask 027 (where the old report and plot writers' fixed 0o644 was wrong too)."""
    from shd_tuner.dirlock import LOCK_NAME

    out = tmp_path / "tune"
    with umask(0o027):
        code, _, err = shd(capsys, "tune", CHECKER, "--scene", "plane", "--size", "40x24",
                        "--points", "200", "--truth-samples", "48", "--population", "4",
                        "--generations", "1", "--repeats", "1", "--workers", "1", "--no-dorn",
                        "--quiet", "-o", out)
    assert code == 0, err
    files = [p for p in out.rglob("*") if p.is_file() and p.name != LOCK_NAME]
    names = {p.relative_to(out).parts[0] for p in files}
    assert {"tune.json", "archive.jsonl", "frontier.json", "time_error.png", "rule_usage.json",
            "rule_usage.md", "report.html", "schedules", "images"} <= names
    wrong = {str(p.relative_to(out)): oct(mode(p)) for p in files if mode(p) != 0o640}
    assert wrong == {}
    assert temporaries(out) == []
