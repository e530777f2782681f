"""1 thread against 2, and how the frame's points are split between the threads.

    .venv/bin/python bench/thread_split.py examples/zigzag.shd [--busy]

The plain shader, SS8 and the all-gaussian variant on the plane at 480x320, each built with
three OpenMP schedules of the point loop (static halves; static chunks of 64; dynamic chunks
of 256), all timed side by side in one job (7 interleaved rounds, each timed run right after
an untimed one) on 1 and 2 threads. --busy runs a busy loop on one core meanwhile, as another
job on the machine would.
"""
import argparse
import subprocess
import sys

import numpy as np

from shd_backend_c import api as backend
from shd_backend_c.api import InterleavedJob, MeasurePool, Timed
from shd_lang.rules.schedule import Schedule
from shd_lang.scene import Scene, compile_scene
from shd_lang.variant import Choice, variant
from shd_render.frame import Frame, frame_values, variant_seed
from shd_render.points import values_for
from shd_tuner.machine import machine

SCHEDULES = ("schedule(static)", "schedule(static, 64)", "schedule(dynamic, 256)")


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("shader")
    p.add_argument("--busy", action="store_true")
    a = p.parse_args()
    dag, binding = compile_scene(a.shader, Scene("plane", "none"))
    frame = Frame(480, 320, 0.4, 1)
    ss8 = Choice.supersample(8)
    vs = {"plain": variant(dag, binding),
          "SS8": variant(dag, binding, ss8, variant_seed(ss8, frame)),
          "gaussian": variant(dag, binding, Choice.smooth(Schedule.uniform("gaussian")))}
    entries, names = [], []
    for name, v in vs.items():
        src = backend.source(v)
        current = next(s for s in SCHEDULES if s in src)
        for sched in SCHEDULES:
            lib = str(backend.build(src.replace(current, sched)))
            var, uni = v.pack(values_for(v, frame_values(frame)))
            for threads in (1, 2):
                entries.append(Timed(lib, v.layout, var, uni, threads))
                names.append((name, sched, threads))
    busy = subprocess.Popen([sys.executable, "-c", "while True: pass"]) if a.busy else None
    try:
        with MeasurePool(timeout=1200) as pool:
            m = pool.measure(InterleavedJob(tuple(entries), 7))
    finally:
        if busy is not None:
            busy.kill()
    mach = machine()
    print(f"{a.shader}, plane, 480x320, commit {mach['commit']}, {mach['cpu']} "
          f"({mach['cores']} cores){', one core busy' if a.busy else ', otherwise idle'}\n")
    print("| variant | loop schedule | threads | median ms | range ms |\n|---|---|---:|---:|---:|")
    for (name, sched, threads), runs in zip(names, m.runs):
        ms = runs * frame.width * frame.height * 1e3
        print(f"| {name} | `{sched}` | {threads} | {np.median(ms):.2f} | "
              f"{ms.min():.2f}–{ms.max():.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
