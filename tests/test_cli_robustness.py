"""Every command with missing, unreadable and wrong-format inputs, outputs that would land on
an input or a directory, conflicting options and huge sizes: a clear message, a non-zero exit
code, no traceback, and nothing the user had is changed."""
import errno
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from shd_cli import main

ROOT = Path(__file__).resolve().parent.parent
PIXEL = "float main(float x, float y) { return fract(x * 0.1) * fract(y * 0.1); }\n"


@pytest.fixture
def work(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "p.shd").write_text(PIXEL)
    (tmp_path / "scene.shd").write_text((ROOT / "examples" / "checkerboard.shd").read_text())
    (tmp_path / "adir").mkdir()
    (tmp_path / "garbage.shd").write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\xff\xfe")
    (tmp_path / "bad.json").write_text("{ not json")
    (tmp_path / "wrong.json").write_text('{"version": 7}')
    (tmp_path / "notimage.png").write_text("hello")
    (tmp_path / "trunc.png").write_bytes(b"\x89PNG\r\n\x1a\n")
    return tmp_path


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    assert "Traceback" not in out.err and "internal error" not in out.err, out.err
    return code, out.err


# Commands that read a program, with what each needs beyond it.
READERS = {
    "check": lambda f: ["check", f],
    "dag": lambda f: ["dag", f],
    "eval": lambda f: ["eval", f, "-i", "x=1", "-i", "y=2"],
    "emit-c": lambda f: ["emit-c", f, "-o", "out.c"],
    "render": lambda f: ["render", f, "--size", "8x8", "-o", "out.png"],
    "render-scene": lambda f: ["render", f, "--scene", "plane", "--size", "8x8", "-o", "out.png"],
    "tune": lambda f: ["tune", f, "--scene", "plane", "-o", "tuned"],
    "repl": lambda f: ["repl", "--load", f, "--no-history"],
}


@pytest.mark.parametrize("command", READERS)
@pytest.mark.parametrize("source, message", [
    ("missing.shd", "cannot read 'missing.shd': no such file"),
    ("adir", "cannot read 'adir': it is a directory"),
    ("garbage.shd", "garbage.shd:1:1: error: file is not UTF-8 text"),
])
def test_a_program_that_cannot_be_read(work, capsys, monkeypatch, command, source, message):
    monkeypatch.setattr("sys.stdin", open(os.devnull))
    code, err = run(capsys, *READERS[command](source))
    assert code == 1 and message in err
    assert not any((work / n).exists() for n in ("out.c", "out.png", "tuned"))


@pytest.mark.parametrize("command", READERS)
def test_a_program_without_permission(work, capsys, monkeypatch, command):
    real = Path.read_bytes

    def denied(self):
        if self.name == "p.shd":
            raise PermissionError(errno.EACCES, "Permission denied", str(self))
        return real(self)

    monkeypatch.setattr(Path, "read_bytes", denied)  # root reads any file: simulate it
    monkeypatch.setattr("sys.stdin", open(os.devnull))
    code, err = run(capsys, *READERS[command]("p.shd"))
    assert code == 1 and "cannot read 'p.shd': Permission denied" in err


@pytest.mark.parametrize("schedule, message", [
    ("missing.json", "cannot read schedule 'missing.json'"),
    ("adir", "cannot read schedule 'adir'"),
    ("bad.json", "bad.json:1:3: schedule is not valid JSON"),
    ("wrong.json", "wrong.json: not a version-1 shd schedule"),
    ("p.shd", "p.shd:1:1: schedule is not valid JSON"),
])
@pytest.mark.parametrize("command", ["eval", "emit-c", "render"])
def test_schedules_that_cannot_be_used(work, capsys, schedule, message, command):
    argv = {"eval": ["eval", "p.shd", "-i", "x=1:0.5", "-i", "y=2"],
            "emit-c": ["emit-c", "p.shd", "-o", "out.c"],
            "render": ["render", "p.shd", "--size", "8x8", "-o", "out.png"]}[command]
    code, err = run(capsys, *argv, "--schedule", schedule)
    assert code == 1 and message in err


@pytest.mark.parametrize("argv, message", [
    (["compare", "missing.png", "notimage.png"], "cannot read 'missing.png': no such file"),
    (["compare", "adir", "notimage.png"], "cannot read 'adir': it is a directory"),
    (["compare", "notimage.png", "trunc.png"], "cannot read 'notimage.png'"),
    (["compare", "trunc.png", "notimage.png"], "cannot read 'trunc.png'"),
    (["compare", "p.shd", "p.shd"], "cannot read 'p.shd'"),
])
def test_images_that_cannot_be_read(work, capsys, argv, message):
    code, err = run(capsys, *argv)
    assert code == 1 and message in err


def test_images_of_different_sizes(work, capsys):
    assert main(["render", "p.shd", "--size", "8x8", "-o", "a.png"]) == 0
    assert main(["render", "p.shd", "--size", "8x6", "-o", "b.png"]) == 0
    capsys.readouterr()
    code, err = run(capsys, "compare", "a.png", "b.png")
    assert code == 1 and "image sizes differ: a.png is 8x8, b.png is 8x6" in err


@pytest.mark.parametrize("argv, message", [
    (["emit-c", "p.shd", "-o", "p.shd"], "-o 'p.shd' is an input of this command"),
    (["emit-c", "p.shd", "-o", "./sub/../p.shd"], "is an input of this command"),
    (["emit-c", "p.shd", "-o", "adir"], "-o 'adir' is a directory; name a file"),
    (["emit-c", "p.shd", "-o", "p.shd/x.c"], "'p.shd' is a file, not a directory"),
    (["emit-c", "p.shd", "--schedule", "keep.json", "-o", "keep.json"], "is an input"),
    (["render", "p.shd", "--size", "8x8", "-o", "dir.png"], "-o 'dir.png' is a directory"),
    (["render", "p.shd", "--size", "8x8", "-o", "p.shd/x.png"], "is a file, not a directory"),
    (["render", "p.shd", "--size", "8x8", "--debug-nan", "--nan-mask", "keep.png", "-o",
      "o.png"], None),  # allowed: keep.png is not an input
    (["compare", "keep.png", "keep2.png", "--heatmap", "keep.png"], "is an input of this command"),
    (["compare", "keep.png", "keep2.png", "--heatmap", "adir"], "is a directory"),
])
def test_outputs_never_land_on_inputs_or_directories(work, capsys, argv, message):
    (work / "sub").mkdir()
    (work / "dir.png").mkdir()
    assert main(["render", "p.shd", "--size", "8x8", "-o", "keep.png"]) == 0
    shutil.copy(work / "keep.png", work / "keep2.png")
    (work / "keep.json").write_text('{"version": 1, "default": "gaussian", "nodes": {}}')
    capsys.readouterr()
    before = {p: p.read_bytes() for p in work.iterdir() if p.is_file()}
    code, err = run(capsys, *argv)
    if message is None:
        assert code == 0
        return
    assert code == 2 and message in err
    assert {p: p.read_bytes() for p in work.iterdir() if p.is_file()} == before


def test_a_failed_command_keeps_the_existing_output(work, capsys):
    (work / "broken.shd").write_text("float main(float x, float y) { return x +; }\n")
    for argv in (["render", "broken.shd", "--size", "8x8", "-o", "kept.png"],
                 ["emit-c", "broken.shd", "-o", "kept.c"]):
        target = work / argv[-1]
        target.write_bytes(b"the user's file")
        code, err = run(capsys, *argv)
        assert code == 1 and "broken.shd:1:42: error:" in err
        assert target.read_bytes() == b"the user's file"


def test_a_disk_that_refuses_the_write(work, capsys, monkeypatch):
    import tempfile

    target = work / "kept.c"
    target.write_bytes(b"the user's file")

    def full(*a, **k):
        raise OSError(errno.ENOSPC, "No space left on device", str(work))

    monkeypatch.setattr(tempfile, "mkstemp", full)
    code, err = run(capsys, "emit-c", "p.shd", "-o", "kept.c")
    assert code == 1 and "No space left on device" in err
    assert target.read_bytes() == b"the user's file"


@pytest.mark.parametrize("argv, code, message", [
    (["render", "p.shd", "--size", "100000x100000", "-o", "o.png"], 2, "--size '100000x100000'"),
    (["render", "p.shd", "--size", "0x10", "-o", "o.png"], 2, "positive sizes"),
    (["render", "p.shd", "--size", "axb", "-o", "o.png"], 2, "expected WxH"),
    (["tune", "scene.shd", "--size", "4000x4000", "-o", "t"], 2, "would take days"),
    (["tune", "scene.shd", "--points", "100000000", "-o", "t"], 2,
     "--points must be from 1 to 1000000"),
    (["tune", "scene.shd", "--truth-samples", "0", "-o", "t"], 2, "--truth-samples must be"),
    (["tune", "scene.shd", "--minutes", "-1", "-o", "t"], 2, "--minutes must be a positive"),
    (["tune", "scene.shd", "--variant-timeout", "nan", "-o", "t"], 2, "--variant-timeout"),
    (["render", "p.shd", "--rule", "gaussian", "--supersample", "4", "-o", "o.png"], 2,
     "choose one of"),
    (["render", "p.shd", "--parallax", "bumps", "-o", "o.png"], 2, "--parallax needs --scene"),
    (["render", "p.shd", "--supersample", "0", "-o", "o.png"], 2, "--supersample needs"),
    (["render", "p.shd", "--threads", "0", "-o", "o.png"], 2, "--threads must be positive"),
    (["render", "p.shd", "--rule", "mc:3", "-o", "o.png"], 2, "mc"),
    (["render", "p.shd", "-o", "o.jpg"], 2, "must end in .png or .exr"),
    (["eval", "p.shd", "-i", "x=1", "-i", "y=2", "--truth", "0"], 2, "--truth needs"),
    (["eval", "p.shd", "-i", "x=1:-1", "-i", "y=2"], 2, "sigma must be a finite number"),
    (["eval", "p.shd", "-i", "x=1", "-i", "y=2", "--rule", "nosuch"], 2, "nosuch"),
    (["tune", "scene.shd", "--no-search", "-o", "fresh"], 1, "holds none yet"),
    (["tune", "scene.shd", "--executor", "ftp://x", "-o", "t"], 1, "unknown executor"),
])
def test_impossible_options(work, capsys, argv, code, message):
    got, err = run(capsys, *argv)
    assert got == code and message in err, err
    assert not any((work / n).exists() for n in ("o.png", "t", "fresh"))


def test_a_non_finite_input_value_is_warned_about(work, capsys):
    code = main(["eval", "p.shd", "-i", "x=1e999", "-i", "y=2"])
    err = capsys.readouterr().err
    assert code == 0 and "warning: input 'x' is not finite (inf)" in err


def test_an_interpreted_render_is_chunked_and_equals_one_evaluation(monkeypatch):
    from shd_lang.binding import Binding
    from shd_lang.compile import compile_source
    from shd_lang.interp import evaluate
    from shd_lang.variant import Choice, variant
    from shd_render import frame as F
    from shd_render import points as P

    dag = compile_source(PIXEL, "p.shd")
    fr = F.Frame(40, 30, 0.0, 1)
    for v in (variant(dag, Binding.pixels()),
              variant(dag, Binding.pixels(), Choice.supersample(16), 3)):
        values = P.values_for(v, F.frame_values(fr))
        whole = evaluate(v.dag, values)
        monkeypatch.setattr(P, "INTERP_CHUNK", 160)  # 10 points of 16 samples a block
        chunked = P.interp_chunked(v, values, 40 * 30)
        monkeypatch.undo()
        assert np.array_equal(whole, chunked, equal_nan=True)


@pytest.mark.gcc
def test_a_long_c_render_runs_in_blocks_with_the_same_result(monkeypatch):
    """A ground truth is one long C run: in blocks (each with its first point's index, which
    the draws depend on) Ctrl-C and kill are handled between blocks; the image is the same."""
    from shd_lang.binding import Binding
    from shd_lang.compile import compile_source
    from shd_lang.variant import Choice, variant
    from shd_render import frame as F
    from shd_render import points as P

    dag = compile_source(PIXEL, "p.shd")
    fr = F.Frame(64, 40, 0.3, 1)
    v = variant(dag, Binding.pixels(), Choice.supersample(64), 5)
    whole = F.render(v, fr, "c", 1).image  # one call
    monkeypatch.setattr(P, "C_BLOCK", 64 * 100)  # blocks of 1024 points
    blocks = P.run(v, F.frame_values(fr), 64 * 40, "c", 1)
    assert np.array_equal(whole, F.lanes_to_image(blocks, 64, 40), equal_nan=True)
