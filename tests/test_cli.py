"""The shd command line: output formats, exit codes, rendering (images read back:
test_cli_images.py)."""
import json
import subprocess
import sys
from pathlib import Path

import pytest

from helpers import shd

ROOT = Path(__file__).resolve().parent.parent
RINGS = ROOT / "examples" / "rings.shd"


@pytest.fixture
def prog(tmp_path):
    def write(src: str, name="p.shd"):
        f = tmp_path / name
        f.write_text(src)
        return f
    return write


def test_eval_scalar_and_vector(capsys, prog):
    f = prog("vec3 main(float x, vec2 p) { return vec3(x, p * 2.0); }")
    code, out, _ = shd(capsys, "eval", f, "-i", "x=0.5", "--input", "p=1,2")
    assert code == 0 and out.strip() == "vec3(0.5, 2.0, 4.0)"
    code, out, _ = shd(capsys, "eval", f, "-i", "x=1", "-i", "p=3")  # one number fills all lanes
    assert out.strip() == "vec3(1.0, 6.0, 6.0)"


def test_eval_json(capsys, prog):
    f = prog("float main(float x) { return x / 0.0; }")
    code, out, _ = shd(capsys, "eval", f, "-i", "x=1", "--json")
    assert code == 0
    assert json.loads(out) == {"type": "float", "mean": ["inf"], "variance": [0.0]}


def test_eval_bool_and_entry(capsys, prog):
    f = prog("bool other(float x, bool b) { return b && x > 0.0; }\n"
             "float main(float x) { return x; }")
    code, out, _ = shd(capsys, "eval", f, "--entry", "other", "-i", "x=1", "-i", "b=true")
    assert code == 0 and out.strip() == "true"
    code, _, err = shd(capsys, "eval", f, "--entry", "nope", "-i", "x=1")
    assert code == 1 and "no entry function 'nope'" in err


def test_check_reports_signature_and_library(capsys, prog):
    code, out, _ = shd(capsys, "check", RINGS)
    assert code == 0 and "vec3 main(float x, float y, float t)" in out
    lib = prog("float helper(float a) { return a * 2.0; }", "lib.shd")
    code, out, _ = shd(capsys, "check", lib)
    assert code == 0 and "library, 1 functions checked" in out


def test_all_errors_are_reported_together(capsys, prog):
    f = prog("float main(float x) {\n  float a = y;\n  vec3 b = vec2(1.0);\n  return a + b;\n}")
    code, _, err = shd(capsys, "check", f)
    assert code == 1
    assert f"{f}:2:13: error: undefined name 'y'" in err
    assert f"{f}:3:12: error: the value of 'b' has type vec2, expected vec3" in err
    assert "2 errors" in err or "3 errors" in err
    assert "  float a = y;\n              ^" in err  # the source line and a caret


def test_dag_listing(capsys):
    code, out, _ = shd(capsys, "dag", RINGS)
    lines = out.splitlines()
    assert code == 0 and lines[0].startswith("# vec3 main(")
    count = int(lines[1].split()[1])
    body = [l for l in lines if l.startswith("%")]
    assert len(body) == count and lines[-1].startswith("output vec3(")


def test_help_explains(capsys):
    for argv in (["--help"], ["eval", "--help"], ["render", "--help"]):
        code, out, _ = shd(capsys, *argv)
        assert code == 0 and "usage: shd" in out
    assert "exit codes" in shd(capsys, "--help")[1]


def test_console_script_runs_as_a_module():
    r = subprocess.run([sys.executable, "-m", "shd_cli", "check", str(RINGS)],
                       capture_output=True, text=True)
    assert r.returncode == 0 and "ok" in r.stdout


def test_failed_render_leaves_existing_output_alone(capsys, tmp_path, prog):
    target = tmp_path / "keep.png"
    target.write_bytes(b"precious")
    bad = prog("vec3 main(float x, float y) { return vec2(x, y); }", "bad.shd")
    code, _, _ = shd(capsys, "render", bad, "-o", target)
    assert code == 1 and target.read_bytes() == b"precious"
    wrong = prog("vec2 main(float x, float y) { return vec2(x, y); }", "wrong.shd")
    code, _, err = shd(capsys, "render", wrong, "-o", target)
    assert code == 1 and "must return float or vec3" in err and target.read_bytes() == b"precious"
    assert shd(capsys, "render", RINGS, "-o", tmp_path / "x.jpg")[0] == 2
    assert shd(capsys, "render", RINGS, "--size", "0x3", "-o", target)[0] == 2
    assert target.read_bytes() == b"precious"


def test_eval_smoothed_with_truth(capsys, prog):
    f = prog("float main(float x) { return sin(x); }")
    code, out, _ = shd(capsys, "eval", f, "-i", "x=0.5:0.3", "--truth", "20000", "--json")
    r = json.loads(out)
    assert code == 0 and set(r) == {"type", "mean", "variance", "truth", "error"}
    import math
    assert r["mean"][0] == pytest.approx(math.sin(0.5) * math.exp(-0.045), rel=1e-12)
    exact = math.sin(0.5) * math.exp(-0.045)  # E sin(X), X ~ N(0.5, 0.3^2)
    assert r["truth"]["mean"][0] == pytest.approx(exact, abs=1e-4)
    assert 0 < r["truth"]["own_error"][0] < 1e-3 and abs(r["error"][0]) < 1e-4
    code, out, _ = shd(capsys, "eval", f, "-i", "x=0.5:0.3", "--rule", "exact")
    lines = out.splitlines()
    assert lines[0].startswith("mean") and lines[1].startswith("variance")
    assert float(lines[0].split()[1]) == pytest.approx(math.sin(0.5))
    assert float(lines[1].split()[1]) == pytest.approx(math.cos(0.5) ** 2 * 0.09)


@pytest.mark.parametrize("argv,code,message", [
    (["-i", "x=0.5:-1"], 2, "sigma must be a finite number >= 0"),
    (["-i", "x=0.5:abc"], 2, "'abc' is not a number"),
    (["-i", "x=0.5:0.1", "--rule", "gaussian:rho="], 2, "--rule: bad rule"),
    (["-i", "x=0.5:0.1", "--rule", "nope"], 2, "--rule: unknown rule 'nope'"),  # a usage error
    (["-i", "x=0.5:0.1", "--truth", "0"], 2, "--truth needs a positive number"),
    (["-i", "x=0.5:0.1,0.2"], 1, "needs 1 sigma, got 2"),
    (["-i", "x=0.5:0.1", "--schedule", "/nonexistent.json"], 1, "cannot read schedule"),
])
def test_eval_smoothing_errors(capsys, prog, argv, code, message):
    f = prog("float main(float x) { return sin(x); }")
    got, _, err = shd(capsys, "eval", f, *argv)
    assert got == code and message in err and "Traceback" not in err


def test_bad_schedule_json(capsys, prog, tmp_path):
    f = prog("float main(float x) { return sin(x); }")
    s = tmp_path / "bad.json"
    s.write_text('{"version": 1, "rules": {')
    code, _, err = shd(capsys, "eval", f, "-i", "x=1:0.1", "--schedule", s)
    assert code == 1 and "schedule is not valid JSON" in err
    s.write_text('{"version": 7}')
    code, _, err = shd(capsys, "eval", f, "-i", "x=1:0.1", "--schedule", s)
    assert code == 1 and "not a version-1 shd schedule" in err


def test_rules_table(capsys):
    code, out, _ = shd(capsys, "rules")
    assert code == 0 and out.startswith("| op | exact | gaussian |")
    assert "| fract | yes | yes | yes | yes | yes | yes | yes |" in out
