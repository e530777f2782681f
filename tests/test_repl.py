"""`shd repl` driven through stdin (in-process, and once as a real process and once through a
pseudo-terminal): every command, located errors that do not end the session, incomplete
input and end of input."""
from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from helpers import repl
from shd_cli.repl.commands import COMMANDS, help_text
from shd_cli.repl.reader import incomplete

ROOT = Path(__file__).resolve().parents[1]


def row(out: str, label: str) -> list[str]:
    """The cells of the first table row starting with `label`."""
    for line in out.splitlines():
        if line.split("  ")[0].strip().rstrip(" *") == label:
            return [c for c in line.split() if c != "*"]
    raise AssertionError(f"no row {label!r} in:\n{out}")


def test_an_expression_shows_every_rule_beside_the_truth():
    out, err, rc = repl("x ~ 0.3 ± 0.25\nfract(x * 3.0)\n")
    assert rc == 0 and err == ""
    for label in ("exact", "dorn", "gaussian", "box", "tent", "truncated", "mc:32", "truth"):
        row(out, label)
    truth_mean = float(row(out, "truth")[1])
    gauss = row(out, "gaussian")
    assert abs(float(gauss[1]) - truth_mean) < 1e-3  # the gaussian fract rule is accurate
    box = row(out, "box")  # the printed error is the rule's mean minus the truth's
    assert float(box[3]) == pytest.approx(float(box[1]) - truth_mean, rel=1e-2)
    assert abs(float(box[3])) > 1e-3
    assert abs(float(row(out, "exact")[1]) - 0.9) < 1e-12  # exact = fract at the mean
    assert "quadrature" in out


def test_the_quadrature_truth_is_accurate_across_jumps():
    # E[fract(y)] for y ~ N(mu, s^2) = 1/2 - sum_k sin(2 pi k mu) exp(-2 pi^2 k^2 s^2) / (pi k)
    import math

    out, _, _ = repl("x ~ 0.3 ± 0.25\nfract(x * 3.0)\n")
    mu, s = 0.9, 0.75
    exact = 0.5 - sum(math.sin(2 * math.pi * k * mu) * math.exp(-2 * (math.pi * k * s) ** 2)
                      / (math.pi * k) for k in range(1, 20))
    assert abs(float(row(out, "truth")[1]) - exact) < 5e-6


def test_the_quadrature_truth_matches_a_closed_form():
    # E[x^2] = mu^2 + sigma^2 and Var[x^2] = 4 mu^2 sigma^2 + 2 sigma^4 for a Gaussian x
    out, _, rc = repl("x ~ 0.5 +- 0.2\nx * x\n")
    assert rc == 0
    t = row(out, "truth")
    assert float(t[1]) == pytest.approx(0.29, rel=1e-6)
    assert float(t[2]) == pytest.approx((4 * 0.25 * 0.04 + 2 * 0.0016) ** 0.5, rel=1e-5)


def test_vector_inputs_and_several_random_lanes_use_the_pattern_truth():
    out, err, rc = repl("p ~ vec2(0.1, 0.2) ± vec2(0.05, 0.1)\n:truth 20000\nlength(p)\np * 2.0\n")
    assert rc == 0, err
    assert "vec2 p ~ vec2(0.1, 0.2) ± vec2(0.05, 0.1)" in out
    assert "truth: 2 x 20000 pattern samples\n" in out
    assert "(0.2, 0.4)" in out  # the vec2 result, per lane
    assert "vec2, smoothed over" in out


def test_only_the_inputs_an_expression_uses_are_smoothed():
    out, _, rc = repl("x ~ 0.3 ± 0.25\np ~ vec2(0.1, 0.2) ± 0.05\nsin(x)\n")
    assert rc == 0
    assert "smoothed over float x ~ 0.3 ± 0.25\n" in out
    assert "quadrature" in out


def test_fixed_inputs_evaluate_without_smoothing():
    out, _, rc = repl("k = 2.0\nk * 3.0\n")
    assert rc == 0 and "float 6  (no random input" in out


def test_functions_over_several_lines_redefinition_and_forget():
    text = ("x ~ 0.3 ± 0.1\nfloat f(float a)\n{\n  return a * a;\n}\nf(x)\n"
            "float f(float a) { return a + 1.0; }\nf(x)\n:functions\n:forget f\nf(x)\n")
    out, err, rc = repl(text)
    means = [float(line.split()[2]) for line in out.splitlines() if line.startswith("gaussian *")]
    assert means[0] == pytest.approx(0.09 + 0.01)  # E[x^2]
    assert means[1] == pytest.approx(1.3)  # the second definition replaced the first
    assert "float f(float a)" in out and "forgot f" in out
    assert "undefined function 'f'" in err and rc == 1


def test_show_chosen_prints_only_the_chosen_rule():
    out, err, rc = repl("x ~ 0.3 ± 0.25\n:show chosen\n:rule dorn\nfract(x)\n:rule fract=exact\n"
                        "fract(x)\n:show all\nfract(x)\n:show some\n")
    tables = out.split("smoothed over")[1:]
    assert row(tables[0], "dorn") and "gaussian" not in tables[0] and "truth" in tables[0]
    assert row(tables[1], "current") and "dorn" not in tables[1]
    assert row(tables[2], "gaussian") and row(tables[2], "current")
    assert "usage: :show all | :show chosen" in err


def test_a_function_still_in_use_is_not_forgotten():
    out, err, rc = repl("x ~ 0.1 ± 0.3\nfloat f(float a) { return a * 2.0; }\n"
                        "float g(float a) { return f(a) + 1.0; }\n:forget f\ng(x)\n")
    assert "'f' is still used (by <input-3>)" in err
    assert float(row(out, "truth")[1]) == pytest.approx(1.2)


def test_nan_in_the_kernel_is_reported():
    out, _, _ = repl("x ~ 0.1 ± 0.3\nsqrt(x)\n")
    assert "warning: 48% of the samples are NaN or infinite" in out


def test_rule_choices_default_and_per_op():
    text = ("x ~ 0.3 ± 0.25\n:rule\n:rule dorn\nfract(x)\n:rule fract=exact\nfract(x)\n"
            ":rule reset\n:rule gaussian:rho=affine\n")
    out, err, rc = repl(text)
    assert rc == 0, err
    assert "rule gaussian\n" in out and "rule dorn\n" in out
    assert re.search(r"^dorn \*", out, re.M)  # the chosen rule is marked
    assert "rule dorn; per op: fract=exact" in out
    cur = row(out, "current")
    assert float(cur[1]) == pytest.approx(0.3)  # exact fract at the mean
    assert "rule gaussian:rho=affine" in out


@pytest.mark.parametrize("command, message", [
    (":rule nosuch", "unknown rule 'nosuch'"),
    (":rule fract=nosuch", "unknown rule 'nosuch'"),
    (":rule nosuchop=exact", "unknown op 'nosuchop'"),
    (":rule mc:7", "n must be one of 2, 4, 8, 16, 32"),
    (":rule gaussian:foo=1", "has no parameter 'foo'"),
    (":bogus", "unknown command ':bogus'"),
    (":helpp", "did you mean ':help'"),
    (":forget nobody", "no input or typed function named 'nobody'"),
    (":load /no/such/file.shd", "cannot read '/no/such/file.shd'"),
    (":dag", "no expression yet"),
    (":plot x 0 1 a.png", "no expression yet"),
    (":truth 5", "N >= 100"),
    (":pixel", "usage: :pixel"),
    ("x ~", "needs a value"),
    ("x ~ 0.3 ± -1.0", "sigma must be finite and >= 0"),
    ("b ~ true ± 0.5", "cannot be random"),
    ("x = 1.0 ± 0.1", "declares a fixed value"),
    ("sin ~ 0.3 ± 0.1", "'sin' is a function name"),
    ("vec2 ~ 0.3", "'vec2' is a type name"),
    ("return = 1.0", "'return' is a keyword"),
    ("q ~ vec2(1.0, 2.0) ± vec3(1.0)", "needs 1 or 2 numbers, got a vec3"),
    ("h ~ 1e400 ± 1.0", "the mean of 'h' is inf"),
])
def test_mistakes_are_reported_and_the_session_goes_on(command, message):
    out, err, rc = repl(f"{command}\ny ~ 0.5 ± 0.1\ny * 2.0\n")
    assert message in err
    assert "Traceback" not in err + out
    assert row(out, "truth")  # the next entry still ran
    assert rc == 1


def test_errors_in_typed_input_are_located_within_the_line():
    out, err, rc = repl("x ~ 0.3 ± 0.25\nx * (2.0 + )\nsin(y)\ndot(x, vec2(1.0))\nx * 2.0\n")
    assert "<input-2>:1:12: error:" in err  # the column of ')' in what was typed
    assert "  x * (2.0 + )\n             ^" in err
    assert "<input-3>:1:5: error: undefined name 'y'" in err
    assert "<input-4>:1:" in err
    assert row(out, "gaussian") and rc == 1


def test_an_error_in_a_definition_points_into_its_lines():
    _, err, _ = repl("float g(float a)\n{\n  return a * b;\n}\n")
    assert "<input-1>:3:14: error: undefined name 'b'" in err


def test_incomplete_input_continues_and_end_of_input_inside_an_entry_fails():
    out, err, rc = repl("x ~ 0.3 ± 0.25\nsin(x *\n  2.0)\n")
    assert rc == 0 and row(out, "gaussian")
    out, err, rc = repl("x ~ 0.3 ± 0.25\nfloat f(float a) {\n return a;\n")
    assert "input ended inside an unfinished entry" in err and rc == 1


def test_end_of_input_and_quit():
    assert repl("") == ("", "", 0)
    out, _, rc = repl("x ~ 0.3 ± 0.1\n:quit\nx * 2.0\n")
    assert rc == 0 and "truth" not in out


def test_help_lists_every_command_with_an_example():
    out, _, _ = repl(":help\n")
    assert out.strip() == help_text().strip()
    for name in COMMANDS:
        if name != "h":
            assert re.search(rf"^  :{name}\b", out, re.M), name
    assert "x ~ 0.3 ± 0.25" in out and ":quit" in out


def test_rules_inputs_and_load(tmp_path):
    lib = tmp_path / "lib.shd"
    lib.write_text('import "math";\nfloat wave(float a) { return abs(fract(a) - 0.5) + tri(a); }\n')
    out, err, rc = repl(f":rules fract pow\n:inputs\nx ~ 0.2 ± 0.3\n:inputs\n:load {lib}\n"
                        ":functions\nwave(x)\n")
    assert rc == 0, err
    assert re.search(r"^fract\s+box, dorn, exact, gaussian", out, re.M)
    assert "no inputs yet" in out and "float x ~ 0.2 ± 0.3" in out
    assert f"loaded {lib}: wave" in out
    assert row(out, "truth")


def test_a_broken_file_is_not_loaded(tmp_path):
    bad = tmp_path / "bad.shd"
    bad.write_text("float h(float a) { return a +; }\n")
    out, err, rc = repl(f":load {bad}\n:functions\n")
    assert f"{bad}:1:" in err and "no functions yet" in out and rc == 1


def test_dag_smoothed_dag_and_c_of_the_last_expression():
    out, err, rc = repl("x ~ 0.3 ± 0.25\nsmoothstep(0.2, 0.4, x)\n:dag\n:rule mc:8\n:smoothed\n:c\n")
    assert rc == 0, err
    assert "float smoothstep %1, %2, %0" in out
    assert "# smoothstep(0.2, 0.4, x), rule mc:8" in out and "mc_mean" in out
    assert "SHD_EXPORT int shd_eval(" in out and "shd_smoothstep" in out


@pytest.mark.parametrize("entries, message", [
    ("p ~ vec2(0.1) ± 0.1\np\n:plot p 0 1 {png}", "plot one lane"),
    ("x ~ 0.3 ± 0.1\nx\n:plot z 0 1 {png}", "'z' is not an input"),
    ("x ~ 0.3 ± 0.1\nx\n:plot x 1 0 {png}", "finite LO < HI"),
    ("x ~ 0.3 ± 0.1\nx\n:plot x 0 1 {jpg}", "written as .png"),
])
def test_plot_mistakes(tmp_path, entries, message):
    text = entries.format(png=tmp_path / "a.png", jpg=tmp_path / "a.jpg")
    _, err, rc = repl(text + "\n")
    assert message in err and rc == 1
    assert not (tmp_path / "a.png").exists() and not (tmp_path / "a.jpg").exists()


def test_pixel_of_a_scene_and_of_a_pixel_shader():
    out, err, rc = repl(":truth 4000\n:pixel examples/checkerboard.shd 240 160 scene=plane "
                        "parallax=none t=0.4\n:pixel examples/rings.shd 300.5 200.5 t=0\n")
    assert rc == 0, err
    assert "examples/checkerboard.shd at pixel (240, 160), scene=plane parallax=none" in out
    assert "examples/rings.shd at pixel (300.5, 200.5), pixel shader" in out
    assert out.count("truth: 2 x 4000 pattern samples\n") == 2


@pytest.mark.parametrize("args, message", [
    ("examples/checkerboard.shd 1 2 scene=cube", "unknown scene 'cube'"),
    ("examples/checkerboard.shd 1 2 parallax=bumps", "parallax= needs scene="),
    ("examples/checkerboard.shd one 2 scene=plane", "X must be a number"),
    ("examples/checkerboard.shd 1 2 scene=plane depth=3", "unknown option 'depth'"),
    ("examples/nosuch.shd 1 2 scene=plane", "nosuch.shd"),
])
def test_pixel_mistakes(args, message):
    _, err, rc = repl(f":pixel {args}\n")
    assert message in err and rc == 1 and "Traceback" not in err


def test_an_internal_error_does_not_end_the_session(monkeypatch):
    from shd_cli.repl import commands

    def boom(session, args, out):
        raise RuntimeError("kaboom")
    monkeypatch.setitem(commands.COMMANDS, "inputs", boom)
    out, err, rc = repl(":inputs\nx ~ 0.5 ± 0.1\n")
    assert "internal error: RuntimeError: kaboom" in err and "float x ~ 0.5" in out


@pytest.mark.parametrize("text, more", [
    ("sin(x", True), ("x +", True), ("x * 2.0", False), ("float f(float a)", True),
    ("float f(float a) { return a; }", False), ("float f(float a) {\n return a;", True),
    ("vec3(1.0, 2.0, 3.0)", False), (":plot x 0 1 (a.png", False), ("x /* note", True),
    ("const float K = 2.0", True), ("const float K = 2.0;", False), ("x ~ 0.3 ± 0.2", False),
])
def test_incomplete(text, more):
    assert incomplete(text) is more


def test_the_real_command_reads_a_pipe():
    env = dict(os.environ, PYTHONIOENCODING="utf-8")
    p = subprocess.run([sys.executable, "-m", "shd_cli", "repl", "--no-history"],
                       input="x ~ 0.3 ± 0.25\nfract(x * 3.0)\n", capture_output=True, text=True,
                       cwd=ROOT, env=env, timeout=120)
    assert p.returncode == 0, p.stderr
    assert "truth: quadrature" in p.stdout and "shd>" not in p.stdout
    p = subprocess.run([sys.executable, "-m", "shd_cli", "repl", "--truth", "5"],
                       input="", capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert p.returncode == 2 and "--truth needs at least 100" in p.stderr


def test_through_a_pseudo_terminal():
    import pty
    import select
    import time

    master, slave = pty.openpty()
    env = dict(os.environ, TERM="xterm", PROMPT_TOOLKIT_NO_CPR="1", COLUMNS="120", LINES="40")
    p = subprocess.Popen([sys.executable, "-m", "shd_cli", "repl", "--no-history"], stdin=slave,
                         stdout=slave, stderr=slave, cwd=ROOT, env=env, close_fds=True)
    os.close(slave)
    seen = b""

    def wait_for(pattern: bytes, timeout=60.0):
        nonlocal seen
        end = time.time() + timeout
        while time.time() < end:
            plain = re.sub(rb"\x1b\[[0-9;?]*[A-Za-z]", b"", seen)
            if re.search(pattern, plain):
                return plain
            ready, _, _ = select.select([master], [], [], 0.1)
            if ready:
                try:
                    seen += os.read(master, 65536)
                except OSError:
                    break
        raise AssertionError(f"{pattern!r} not seen in {seen[-500:]!r}")

    try:
        wait_for(rb"shd>")
        os.write(master, "x ~ 0.3 ± 0.25\r".encode())
        wait_for(rb"float x ~ 0\.3")
        os.write(master, b"fract(x * 3.0\r")
        wait_for(rb"\.\.\.>")  # the continuation prompt
        os.write(master, b")\r")
        wait_for(rb"truth: quadrature")
        os.write(master, b"sin(q)\r")
        wait_for(rb"<input-3>:1:5: error: undefined name 'q'")
        os.write(master, b":quit\r")
        assert p.wait(timeout=60) == 0  # errors at a terminal do not fail the exit code
    finally:
        if p.poll() is None:
            p.kill()
        os.close(master)
