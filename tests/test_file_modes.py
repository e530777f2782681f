"""Every file shd writes gets the mode a plain open() would give it (0o666 less the umask;
0o777 less the umask for a built library), whoever writes it, and a failed write leaves no
temporary file and the file it was replacing as it was (shd_lang.fileio)."""
import contextlib
import importlib.util
import os
import stat
from pathlib import Path

import pytest

from shd_cli import main
from shd_lang import fileio
from shd_lang.fileio import EXECUTABLE_MODE, FILE_MODE, atomic_path, atomic_write

ROOT = Path(__file__).resolve().parent.parent
CHECKER = ROOT / "examples" / "checkerboard.shd"
PIXEL = "float main(float x, float y) { return fract(x * 0.1) + 0.0 * y; }\n"
UMASKS = [0o022, 0o027]

needs_images = pytest.mark.skipif(importlib.util.find_spec("OpenImageIO") is None,
                                  reason="needs OpenImageIO (the images extra)")
needs_plot = pytest.mark.skipif(importlib.util.find_spec("matplotlib") is None,
                                reason="needs matplotlib (the plot extra)")


@contextlib.contextmanager
def umask(mask: int):
    old = os.umask(mask)
    try:
        yield
    finally:
        os.umask(old)


def mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


def temporaries(folder: Path) -> list[Path]:
    return [p for p in folder.rglob("*") if p.name.startswith(fileio.TEMP_PREFIX)]


def shd(capsys, *argv) -> tuple[int, str]:
    code = main([str(a) for a in argv])
    return code, capsys.readouterr().err


# ---- the helper ------------------------------------------------------------------------------
@pytest.mark.parametrize("mask", UMASKS + [0o002, 0o077], ids=oct)
def test_the_umask_is_read_without_changing_it(mask):
    with umask(mask):
        assert fileio.umask() == mask
        assert fileio.umask() == mask
        assert os.umask(mask) == mask


def test_the_umask_without_proc(monkeypatch):
    """Where /proc/self/status cannot be read, the umask is set and restored to read it."""
    def no_proc(*args, **kwargs):
        raise FileNotFoundError(2, "No such file or directory", "/proc/self/status")

    monkeypatch.setattr(fileio, "open", no_proc, raising=False)
    with umask(0o027):
        assert fileio.umask() == 0o027 and os.umask(0o027) == 0o027


@pytest.mark.parametrize("mask", UMASKS, ids=oct)
def test_atomic_write_gives_the_umask_mode(tmp_path, mask):
    with umask(mask):
        atomic_write(tmp_path / "a.txt", "text é\n")
        atomic_write(tmp_path / "b.bin", b"\0\1")
        atomic_write(tmp_path / "lib.so", b"ELF", mode=EXECUTABLE_MODE)
        with atomic_path(tmp_path / "sub" / "c.dat") as tmp:
            tmp.write_bytes(b"by name")
    assert (tmp_path / "a.txt").read_bytes() == "text é\n".encode()
    assert (tmp_path / "b.bin").read_bytes() == b"\0\1"
    assert (tmp_path / "sub" / "c.dat").read_bytes() == b"by name"
    for name in ("a.txt", "b.bin", "sub/c.dat"):
        assert mode(tmp_path / name) == FILE_MODE & ~mask, name
    assert mode(tmp_path / "lib.so") == EXECUTABLE_MODE & ~mask
    assert temporaries(tmp_path) == []


def test_a_replaced_file_gets_the_umask_mode_not_its_old_one(tmp_path):
    path = tmp_path / "out.json"
    path.write_text("old")
    path.chmod(0o600)
    with umask(0o022):
        atomic_write(path, "new")
    assert path.read_text() == "new" and mode(path) == 0o644


def test_the_temporary_file_is_beside_the_file_with_its_suffix(tmp_path):
    with atomic_path(tmp_path / "image.png") as tmp:
        assert tmp.parent == tmp_path and tmp.suffix == ".png" and tmp.is_file()
        assert tmp.name.startswith(fileio.TEMP_PREFIX)


@pytest.mark.parametrize("exc", [OSError(28, "No space left on device"), KeyboardInterrupt()])
def test_a_failed_write_leaves_no_temporary_and_the_old_file(tmp_path, exc):
    path = tmp_path / "frontier.json"
    path.write_text("the old frontier")
    path.chmod(0o640)
    before = path.stat()
    with pytest.raises(type(exc)):
        with atomic_path(path) as tmp:
            tmp.write_text("half a new fron")
            raise exc
    after = path.stat()
    assert path.read_text() == "the old frontier"
    assert (after.st_ino, after.st_mtime_ns, mode(path)) == (before.st_ino, before.st_mtime_ns,
                                                             0o640)
    assert temporaries(tmp_path) == []
    with pytest.raises(OSError):  # and a new file is not created at all
        with atomic_path(tmp_path / "new.json") as tmp:
            tmp.write_text("partial")
            raise OSError(5, "I/O error")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["frontier.json"]


# ---- every writer ----------------------------------------------------------------------------
@pytest.mark.parametrize("mask", UMASKS, ids=oct)
def test_emit_c_output(tmp_path, capsys, mask):
    out = tmp_path / "p.c"
    with umask(mask):
        code, err = shd(capsys, "emit-c", CHECKER, "--entry", "shade", "-o", out)
    assert code == 0, err
    assert out.read_text().startswith("/* Generated by shd") and mode(out) == FILE_MODE & ~mask
    assert temporaries(tmp_path) == []


@needs_images
@pytest.mark.parametrize("mask", UMASKS, ids=oct)
@pytest.mark.parametrize("suffix", [".png", ".exr"])
def test_rendered_images(tmp_path, capsys, mask, suffix):
    prog = tmp_path / "p.shd"
    prog.write_text(PIXEL)
    out = tmp_path / "img" / f"x{suffix}"
    with umask(mask):
        code, err = shd(capsys, "render", prog, "--backend", "interp", "--size", "8x6",
                        "-o", out)
    assert code == 0, err
    assert mode(out) == FILE_MODE & ~mask
    assert temporaries(tmp_path) == []


@needs_images
@pytest.mark.gcc
def test_ground_truth_cache_and_built_library(tmp_path, capsys, monkeypatch):
    """The .npy ground truth and the shared library, in a fresh cache under umask 027."""
    cache = tmp_path / "cache"
    monkeypatch.setenv("SHD_CACHE_DIR", str(cache))
    prog = tmp_path / "p.shd"
    prog.write_text(PIXEL)
    with umask(0o027):
        code, err = shd(capsys, "render", prog, "--ground-truth", "--samples", "4",
                        "--size", "8x6", "-o", tmp_path / "gt.png")
    assert code == 0, err
    npys = list((cache / "truth").glob("*.npy"))
    libs = list(cache.glob("shd-*.so"))
    assert len(npys) == 1 and libs
    assert mode(npys[0]) == 0o640
    assert all(mode(lib) == 0o750 for lib in libs)
    assert mode(tmp_path / "gt.png") == 0o640
    assert temporaries(tmp_path) == []


@needs_images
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
    code, err = shd(capsys, "render", prog, "--backend", "interp", "--size", "8x6", "-o", out)
    assert code == 1 and "No space left" in err and "Traceback" not in err
    assert out.read_bytes() == b"the old image"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.shd", "x.png"]


@needs_images
@needs_plot
@pytest.mark.gcc
def test_every_file_of_a_tune(tmp_path, capsys):
    """Under umask 027 (where the old report and plot writers' fixed 0o644 was wrong too)."""
    from shd_tuner.dirlock import LOCK_NAME

    out = tmp_path / "tune"
    with umask(0o027):
        code, err = shd(capsys, "tune", CHECKER, "--scene", "plane", "--size", "40x24",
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
