"""Argument parsing for `shd`: one sub-command per job, with help that explains."""
from __future__ import annotations

import argparse

from shd_render.truth import SAMPLES as TRUTH_SAMPLES

from . import commands, render, tune
from .repl import cmd_repl
from .variant_args import add_choice_options, add_program_options


EPILOG = """\
exit codes: 0 ok, 1 error in the program or its inputs, 2 usage error, 70 internal error.
Run 'shd COMMAND --help' for the options of one command."""


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="shd",
        description="shd: a small shading language whose compiler band-limits (anti-aliases) "
                    "procedural shaders.",
        epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--version", action="version", version=f"shd {commands.version()}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", required=True)

    c = sub.add_parser("check", help="type-check a .shd file and report every error",
                       description="Parse and type-check FILE and everything it imports. "
                       "Builds the entry function if the file has one; a library module "
                       "without 'main' has all its functions checked. With --scene, the "
                       "shader bound to the scene; with a variant option, that variant is "
                       "lowered too (a schedule that does not fit the program is an error).")
    c.add_argument("file", metavar="FILE.shd")
    add_program_options(c, entry_help="entry function to build (default: main, if defined)",
                        entry_default=None)
    add_choice_options(c)
    c.set_defaults(handler=commands.cmd_check)

    d = sub.add_parser("dag", help="print the typed scalar DAG of a program, one node a line",
                       description="Print the DAG of the entry function (or, with --scene, of "
                       "the shader bound to the scene) after inlining, unrolling, scalarizing, "
                       "constant folding and common-subexpression elimination: node count, "
                       "then one line per node (index, kind, op, arguments, source location, "
                       "structural id). With --rule, --schedule or --supersample: the DAG of "
                       "that variant (a smoothed one's outputs are the means, then the "
                       "variances).")
    d.add_argument("file", metavar="FILE.shd")
    add_program_options(d)
    add_choice_options(d)
    d.set_defaults(handler=commands.cmd_dag)

    e = sub.add_parser("eval", help="evaluate (and smooth) a program at one point",
                       description="Evaluate the entry function with the interpreter. Each "
                       "parameter gets a value with --input NAME=VALUE; VALUE is a number, "
                       "or a comma list for a vector (vec3: 1,2,3; one number fills all lanes); "
                       "bool parameters take true/false. NAME=MEAN:SIGMA makes the input a "
                       "Gaussian with that mean and standard deviation (per lane, independent); "
                       "then the program is smoothed (with --rule, default gaussian, or "
                       "--schedule) and the smoothed mean and variance of each output lane are "
                       "printed.",
                       epilog="examples:\n  shd eval examples/rings.shd --input x=10 --input "
                       "y=20.5 --input t=0\n  shd eval examples/rings.shd -i x=100:0.5 "
                       "-i y=20.5:0.5 -i t=0 --rule gaussian --truth 100000",
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    e.add_argument("file", metavar="FILE.shd")
    add_program_options(e)
    e.add_argument("--input", "-i", metavar="NAME=VALUE", action="append", default=[],
                   help="value of one entry parameter (repeat for each); with --scene, x, y, "
                   "t and path, x and y random with sigma 0.5 unless a NAME=MEAN:SIGMA says")
    add_choice_options(e)
    e.add_argument("--truth", type=int, metavar="N",
                   help="also print the ground truth (the mean over the random inputs' "
                   "Gaussians: two seeded estimates of N pattern samples each, with their own "
                   "error) and the rule's error against it")
    e.add_argument("--backend", choices=("interp", "c"), default="interp",
                   help="interp: the numpy reference interpreter (default); c: emit C, build "
                   "it with gcc (cached) and run it through ctypes")
    e.add_argument("--json", action="store_true",
                   help='print {"type", "mean", "variance"} as JSON (lists, even for a scalar; '
                   'non-finite numbers as the strings "nan", "inf", "-inf")')
    e.add_argument("--debug-nan", action="store_true",
                   help="if an output is NaN or infinite, name the node that produced it "
                   "(op and source line:col), traced by the interpreter")
    e.set_defaults(handler=commands.cmd_eval)

    c = sub.add_parser("emit-c", help="write the C translation unit of a program's variant",
                       description="Emit the C code of FILE's entry function, or with --scene "
                       "of the shader bound to the scene (x, y per pixel with sigma 0.5, t and "
                       "path per-call uniforms): plain, or smoothed if a random input is given "
                       "(--sigma, or a scene; with --rule, default gaussian, or --schedule, "
                       "e.g. one that shd tune saved), or supersampled (--supersample N). The "
                       "entry point it exports: docs/backend_c.md#the-generated-file.",
                       formatter_class=argparse.RawDescriptionHelpFormatter,
                       epilog="examples:\n  shd emit-c examples/checkerboard.shd --scene plane "
                       "--parallax ripples --schedule out/tune/schedules/ours-12.json "
                       "--no-variance --standalone -o ours.c\n  shd emit-c examples/rings.shd "
                       "--sigma x=0.5 --sigma y=0.5 --varying x,y -o rings.c")
    c.add_argument("file", metavar="FILE.shd")
    c.add_argument("-o", "--output", required=True, metavar="OUT.c",
                   help="C file to write (written atomically)")
    add_program_options(c)
    c.add_argument("--sigma", action="append", default=[], metavar="NAME=SIGMA",
                   help="without --scene: standard deviation of a random input (vectors: a "
                   "comma list)")
    c.add_argument("--varying", metavar="NAMES",
                   help="without --scene: comma list of per-point inputs; the others are "
                   "per-call uniforms (default: every input is per-point)")
    add_choice_options(c)
    c.add_argument("--no-variance", action="store_true",
                   help="compute only the smoothed means (what a renderer needs)")
    c.add_argument("--standalone", action="store_true",
                   help="paste backend_c/prelude.h into the file instead of #including it, so "
                   "that plain gcc builds it anywhere (gcc -O2 -fopenmp -shared -fPIC OUT.c "
                   "-lm)")
    c.set_defaults(handler=commands.cmd_emit_c)

    g = sub.add_parser(
        "emit-glsl", help="write a GLSL fragment shader of a variant (Shadertoy, GL, WebGL2)",
        description="Emit a float32 GLSL fragment shader of FILE: a scene shader (--scene) or a "
        "pixel shader main(float x, float y[, float t]), smoothed under --rule (default "
        "gaussian) or --schedule (e.g. one shd tune saved), supersampled (--supersample N), or "
        "plain (--rule exact computes the plain image). Flavors: shadertoy (mainImage, t is "
        "iTime; paste into shadertoy.com), glsl330 (desktop OpenGL 3.3+) and es300 (OpenGL ES "
        "3.0, WebGL2), the last two standalone with uniforms shd_resolution, shd_t and "
        "shd_path. The pixel convention, the uniforms and the float32 accuracy: "
        "docs/backend_glsl.md.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="examples:\n  shd emit-glsl examples/checkerboard.shd --scene plane --schedule "
        "out/tune/schedules/ours-12.json --flavor shadertoy -o cb.glsl\n  shd emit-glsl "
        "examples/rings.shd --rule gaussian --flavor es300 -o rings.frag")
    g.add_argument("file", metavar="FILE.shd")
    g.add_argument("-o", "--output", required=True, metavar="OUT.glsl",
                   help="GLSL file to write (written atomically)")
    add_program_options(g)
    add_choice_options(g)
    g.add_argument("--flavor", choices=("shadertoy", "glsl330", "es300"), default="shadertoy",
                   help="what the shader plugs into (default: shadertoy)")
    g.add_argument("--fit", metavar="WxH",
                   help="scale the canvas to a WxH frame (default: 1 frame pixel per canvas "
                   "pixel; a scene in the shadertoy flavor: its 480x320 view)")
    g.add_argument("--camera-path", type=int, default=1, choices=(1, 2),
                   help="the camera path a Shadertoy shader is written for (its SHD_PATH; the "
                   "other flavors take it as the uniform shd_path; default: 1)")
    g.set_defaults(handler=commands.cmd_emit_glsl)

    rp = sub.add_parser(
        "repl", help="try smoothing rules interactively",
        description="An interactive session: declare random inputs (x ~ 0.3 ± 0.25), define "
        "functions, type expressions and see their smoothed mean and standard deviation under "
        "every rule beside a numerical ground truth; show DAGs and C, plot (PNG) and evaluate "
        "a shader at a pixel. :help inside lists every command. Line editing and history "
        "(~/.shd_history) need prompt_toolkit (pip install 'shd-smooth[repl]'); without it, "
        "or when input is piped, plain lines are read. Piped input exits with 1 if an entry "
        "failed.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="examples:\n  shd repl\n  printf 'x ~ 0.3 ± 0.25\\nfract(x * 3.0)\\n' | shd repl\n"
        "  shd repl --load examples/rings.shd")
    rp.add_argument("--load", action="append", default=[], metavar="FILE.shd",
                    help="load a file's functions first (repeatable)")
    rp.add_argument("--truth", type=int, metavar="N",
                    help="samples in each of the ground truth's two estimates when several "
                    "input lanes are random (default: 200000; one random lane uses quadrature)")
    rp.add_argument("--no-history", action="store_true",
                    help="do not read or write ~/.shd_history")
    rp.set_defaults(handler=cmd_repl)

    ru = sub.add_parser("rules", help="list the smoothing rules of every op",
                        description="Print, for every op, the smoothing rules it has (a "
                        "markdown table generated from the rule registry).")
    ru.set_defaults(handler=commands.cmd_rules)

    r = sub.add_parser("render", help="render an image of a shader in a scene (or a pixel shader)",
                       description="Render FILE. With --scene, FILE is a shader defining "
                       "'shade' (docs/scenes.md#shaders-in-a-scene), bound to a geometry and a parallax "
                       "mapping; without it, FILE's entry takes 'float x, float y' (pixel "
                       "centres, y downward) and optionally 'float t'. By default the plain "
                       "program is rendered (one sample per pixel); --rule/--schedule render "
                       "the smoothed program, --supersample N the N-sample Gaussian "
                       "supersampling baseline (sigma 0.5 px), --ground-truth the reference "
                       "(cached on disk). PNG is 8-bit with values clamped to [0, 1]; EXR is "
                       "float. The time printed excludes compiling and file I/O.",
                       formatter_class=argparse.RawDescriptionHelpFormatter,
                       epilog="example:\n  shd render examples/checkerboard.shd --scene plane "
                       "--parallax ripples --rule gaussian -o out/checker.png")
    r.add_argument("file", metavar="FILE.shd")
    r.add_argument("-o", "--output", required=True, metavar="OUT.png|OUT.exr",
                   help="image to write (written atomically: a failed render leaves it as it was)")
    add_program_options(r)
    r.add_argument("--camera-path", type=int, default=1, choices=(1, 2),
                   help="camera path (default: 1)")
    r.add_argument("--size", default="480x320", metavar="WxH", help="image size (default: 480x320)")
    r.add_argument("--time", type=float, default=0.0, metavar="T",
                   help="time t, a per-frame uniform (default: 0)")
    add_choice_options(r)
    r.add_argument("--ground-truth", action="store_true",
                   help="render the ground truth (cached by program, frame, size and samples): "
                   "the mean of two independent estimates, with its own error printed")
    r.add_argument("--samples", type=int, default=TRUTH_SAMPLES,
                   help="samples per pixel in each of the ground truth's two estimates "
                   f"(default: {TRUTH_SAMPLES})")
    r.add_argument("--backend", choices=("c", "interp", "glsl"), default="c",
                   help="c (default), the slow numpy interpreter, or glsl: float32 on "
                   "OpenGL through EGL (needs the 'gpu' extra; docs/backend_glsl.md)")
    r.add_argument("--threads", type=int, default=1, help="threads for the C backend (default: 1)")
    r.add_argument("--debug-nan", action="store_true",
                   help="report how many pixels are NaN or infinite and the node (op and "
                   "source line:col) that produced them, traced by the interpreter at those "
                   "pixels")
    r.add_argument("--nan-mask", metavar="MASK.png",
                   help="with --debug-nan: also write a mask, white where a pixel is NaN or "
                   "infinite")
    r.add_argument("--denoise", metavar="H",
                   help="denoise the image (non-local means on a Laplacian pyramid, strength H "
                   "on the finest level; for Monte-Carlo variants, e.g. --supersample or mc "
                   "rules). Needs pip install 'shd-smooth[denoise]'. Its time is included in "
                   "the time printed")
    r.add_argument("--denoise-coarse", metavar="C",
                   help="strength on the pyramid's coarser levels (default: 10, the paper's)")
    r.add_argument("--denoise-levels", metavar="L",
                   help="pyramid levels, 1 to 6 (default: 3, the paper's; 1 filters the "
                   "image itself)")
    r.set_defaults(handler=render.cmd_render)

    t = sub.add_parser(
        "tune", help="search for the fastest smoothed variants at each error (Pareto frontier)",
        description="Tune FILE (a shader defining 'shade') in a scene: a genetic search over "
        "per-node rule choices (exact, dorn, gaussian, mc:N; rho zero/affine/sampled) for the "
        "time-error Pareto frontier, on a fixed seeded set of tuning points with a cached "
        "ground truth; the same search restricted to exact and dorn (the Dorn et al. "
        "baseline); then both frontiers, the plain shader and supersampling with 2..32 "
        "samples (a fixed sample pattern, as a renderer draws it, and the paper's independent "
        "jitters) are re-measured on full frames at the held-out times t = 0.1, 0.4, 0.7 "
        "(path 1, and path 2 for transfer; frame time single-threaded at t = 0.4). DIR gets "
        "frontier.json, the schedules, images, time_error.png, rule_usage.json and "
        "report.html. An existing DIR from the same program and settings is resumed, never "
        "overwritten: the search replays its archive and continues (give more --minutes or "
        "--generations to extend it).",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="examples:\n  shd tune examples/checkerboard.shd --scene plane --minutes 10 "
        "-o out/tune-checker\n  shd tune examples/bricks.shd --scene plane --executor "
        "tcp://10.0.0.5:8786 -o out/tune-bricks")
    t.add_argument("file", metavar="FILE.shd")
    t.add_argument("-o", "--output", required=True, metavar="DIR",
                   help="result directory (created; resumed if it holds this tune)")
    add_program_options(t, scene_default="plane")
    t.add_argument("--minutes", type=float, metavar="M",
                   help="wall-clock budget of the two searches (default: none; the searches "
                   "stop after --generations). With a budget, our search goes on past "
                   "--generations until the budget ends")
    t.add_argument("--dorn-share", type=float, default=0.3, metavar="F",
                   help="share of --minutes the Dorn-only search gets first (default: 0.3); if it "
                   "stops there, it goes on with what our search leaves of the budget")
    t.add_argument("--no-dorn", action="store_true", help="skip the Dorn-only search")
    t.add_argument("--seed", type=int, default=2, help="seed of the search (default: 2)")
    t.add_argument("--population", type=int, default=40, help="population (default: 40)")
    t.add_argument("--generations", type=int, default=20,
                   help="generations, the first included (default: 20)")
    t.add_argument("--size", default="480x320", metavar="WxH",
                   help="frame size of the tuning points and the reported frames "
                   "(default: 480x320)")
    t.add_argument("--points", type=int, default=5000,
                   help="tuning points (default: 5000)")
    t.add_argument("--truth-samples", type=int, default=TRUTH_SAMPLES,
                   help="ground-truth samples per point and per pixel, in each of the truth's "
                   f"two independent estimates (default: {TRUTH_SAMPLES})")
    t.add_argument("--repeats", type=int, default=5,
                   help="rounds of the re-measured frame times: every variant is timed once "
                   "per round, in turn, each time right after an untimed run; a time is the "
                   "median of its rounds (default: 5)")
    t.add_argument("--threads", type=int, default=0,
                   help="threads of the multi-threaded frame time (default: all cores)")
    t.add_argument("--time-on", choices=("c", "glsl"), default="c",
                   help="what variants are timed as: c (default: the C backend, 1 and THREADS "
                   "threads) or glsl (GLSL draws on the OpenGL at hand, ended by glFinish, so "
                   "the frontier is tuned for that GPU; on llvmpipe these are CPU timings). "
                   "Errors are the C renders' either way")
    t.add_argument("--executor", metavar="process|tcp://HOST:PORT",
                   help="where variants are compiled and evaluated: a local process pool "
                   "(default) or a Dask distributed scheduler (needs shd-smooth[dask])")
    t.add_argument("--workers", type=int, metavar="N",
                   help="processes of the local pool (default: all cores)")
    t.add_argument("--variant-timeout", type=float, default=480.0, metavar="S",
                   help="a variant that runs longer than S seconds fails (default: 480)")
    t.add_argument("--variant-memory", type=float, metavar="GIB",
                   help="a variant whose measuring process needs more than GIB GiB of memory "
                   "fails, and the tune goes on (default: half the machine's memory; 0: no "
                   "limit)")
    t.add_argument("--denoise", metavar="H[,H...]",
                   help="also offer denoised copies of our frontier variants that use Monte "
                   "Carlo, one per setting (non-local means on a Laplacian pyramid, strength H "
                   "on the finest level; the denoiser's time is added to theirs), e.g. "
                   "10,20,30,40. Needs pip install 'shd-smooth[denoise]'")
    t.add_argument("--denoise-coarse", metavar="C[,C...]",
                   help="strengths on the coarser levels to try too (default: 10, the paper's)")
    t.add_argument("--denoise-levels", metavar="L[,L...]",
                   help="pyramid levels to try, 1 to 6 (default: 3, the paper's; 1 filters the "
                   "image itself). Every combination of H, C and L is a setting")
    t.add_argument("--no-search", action="store_true",
                   help="re-measure an existing tune in DIR without searching further (e.g. "
                   "to add --denoise candidates to it)")
    t.add_argument("--debug-nan", action="store_true",
                   help="for every re-measured variant whose frames have NaN or infinite "
                   "pixels: the node that produced them (in frontier.json and the report) "
                   "and a mask image beside its image")
    t.add_argument("--quiet", action="store_true", help="no progress bar")
    t.set_defaults(handler=tune.cmd_tune)

    cm = sub.add_parser("compare", help="RMSE between two images (and a heat map)",
                        description="Print the RMSE between IMAGE and REFERENCE after clamping "
                        "both to [0, 1] (the paper's error); NaN counts as 0 and is reported.")
    cm.add_argument("image")
    cm.add_argument("reference")
    cm.add_argument("--heatmap", metavar="OUT.png", help="write a per-pixel error heat map")
    cm.set_defaults(handler=render.cmd_compare)
    return p
