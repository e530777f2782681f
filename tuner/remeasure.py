"""Re-measuring variants on full frames (docs/benchmark.md#reported-error-and-time), which is what reports show.

A variant (shd_lang.variant: the plain shader, a supersampled one, or a smoothed one under a
schedule) is bound as frames bind it, the pixel position varying and time and camera path
per-frame uniforms, and compiled; then, in an isolated measuring process:
- error: clamped RMSE against the cached ground truth at each held-out time on path 1, and
  on path 2 for transfer; NaN values count as 0 and are counted;
- frame time (`time`, once every variant's errors are measured, nothing else running): the
  t = `time_frame` frame of path 1, all the variants side by side in one job, on one thread
  and on `threads` threads, `repeats` rounds that time each once in turn (A B C A B C ...),
  each timed run right after an untimed run of the same program; a time is the median of its
  rounds, and every round is kept.
Errors are cached per (C source, frame settings) in a JSON-lines file, so a resumed tune
does not measure a variant twice (images are not cached: the caller keeps them as PNG);
times are measured again in every session, side by side with what they are compared to.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from shd_backend_c.api import (InterleavedJob, Job, MeasurePool, Timed, build_or_reason,
                                key as source_key, source)
from shd_backend_glsl.api import time_frames
from shd_lang.binding import Binding
from shd_lang.diagnostics import InternalError
from shd_lang.dag import Dag
from shd_lang.variant import Variant
from shd_render.denoise import denoise, timed_denoise
from shd_render.image_error import rmse
from shd_render.frame import Frame, frame_values, lanes_to_image
from shd_render.points import values_for
from shd_render.truth import SAMPLES, ground_truth


@dataclass(frozen=True)
class FrameSettings:
    width: int = 480
    height: int = 320
    times: tuple[float, ...] = (0.1, 0.4, 0.7)
    time_frame: float = 0.4
    paths: tuple[int, ...] = (1, 2)  # the first is the tuned path; the others are transfer
    truth_samples: int = SAMPLES
    repeats: int = 5
    threads: int = 2
    time_on: str = "c"  # "glsl": frame times are GLSL draws (one number: no thread count)

    def frame(self, time: float, path: int) -> Frame:
        return Frame(self.width, self.height, time, path)

    def key(self) -> str:
        return json.dumps([self.width, self.height, self.times, self.time_frame, self.paths,
                           self.truth_samples, self.repeats, self.threads]
                          + ([self.time_on] if self.time_on != "c" else []))


@dataclass
class Measured:
    ok: bool
    reason: str | None = None
    frame_ms: float | None = None
    frame_ms_threads: float | None = None
    errors: dict[str, float] | None = None  # path 1, by time
    transfer_errors: dict[str, float] | None = None  # the other paths, by time (averaged)
    nan: int = 0
    # the frame times are medians of rounds measured side by side (FrameHarness.time)
    frame_ms_runs: list[float] | None = None
    frame_ms_threads_runs: list[float] | None = None

    @property
    def error(self) -> float | None:
        return float(np.mean(list(self.errors.values()))) if self.errors else None

    @property
    def transfer_error(self) -> float | None:
        return float(np.mean(list(self.transfer_errors.values()))) if self.transfer_errors \
            else None

    def to_json(self) -> dict:
        return {"ok": self.ok, "reason": self.reason, "frame_ms": self.frame_ms,
                "frame_ms_threads": self.frame_ms_threads, "errors": self.errors or {},
                "error": self.error, "transfer_errors": self.transfer_errors or {},
                "transfer_error": self.transfer_error, "nan": self.nan,
                "frame_ms_runs": self.frame_ms_runs,
                "frame_ms_threads_runs": self.frame_ms_threads_runs}

    @staticmethod
    def from_json(d: dict) -> "Measured":
        return Measured(d["ok"], d.get("reason"), d.get("frame_ms"), d.get("frame_ms_threads"),
                        d.get("errors") or None, d.get("transfer_errors") or None, d.get("nan", 0),
                        d.get("frame_ms_runs"), d.get("frame_ms_threads_runs"))


class FrameHarness:
    def __init__(self, dag: Dag, binding: Binding, settings: FrameSettings, pool: MeasurePool,
                 cache_path: Path | None = None, timeout: float = 480.0,
                 note: Callable[[str], None] = lambda s: None):
        self.dag, self.binding, self.s = dag, binding, settings
        self.pool, self.timeout, self.note = pool, timeout, note
        self.cache_path = cache_path
        self.cache: dict[str, dict] = {}
        if cache_path is not None and cache_path.exists():
            for line in cache_path.read_text().splitlines():
                try:
                    d = json.loads(line)
                    self.cache[d["key"]] = d
                except (ValueError, KeyError):
                    continue  # a torn line: measure that variant again
        self._truth: dict[tuple[float, int], np.ndarray] = {}
        self.truth_rmse: dict[tuple[float, int], float] = {}  # each truth's own error

    def truth(self, time: float, path: int) -> np.ndarray:
        if (time, path) not in self._truth:
            frame = self.s.frame(time, path)
            self.note(f"ground truth: path {path}, t = {time:g}, {frame.width}x{frame.height}, "
                      f"{self.s.truth_samples} samples per pixel")
            t = ground_truth(self.dag, self.binding, frame, self.s.truth_samples)
            if not t.cached:
                self.note(f"  computed in {t.seconds:.1f} s (cached for next time); its own "
                          f"RMSE {t.own_rmse:.2g}")
            self._truth[(time, path)] = np.clip(t.image, 0.0, 1.0)
            self.truth_rmse[(time, path)] = t.own_rmse
        return self._truth[(time, path)]

    def measure(self, v: Variant, need_image: bool = True) -> tuple[Measured, np.ndarray | None]:
        """The measurement and the t = time_frame path-1 image. A measurement found in the
        cache is not repeated; its image is rendered again (one frame) only if `need_image`.
        The image is None when the variant failed."""
        text = source(v)
        key = source_key(text) + "|" + self.s.key()
        if key in self.cache:
            m = Measured.from_json(self.cache[key]["measured"])
            if not (m.ok and need_image):
                return m, None
            lib, reason = build_or_reason(text)
            if lib is None:
                return Measured(False, reason), None
            run = self._run(lib, v, self.s.time_frame, self.s.paths[0], 1, self.s.threads)
            return (m, self._image(run.outputs)) if run.ok else (Measured(False, run.reason), None)
        m, image = self._measure(text, v)
        if self.cache_path is not None:
            rec = {"key": key, "measured": m.to_json()}
            with self.cache_path.open("a") as fh:
                fh.write(json.dumps(rec, sort_keys=True) + "\n")
            self.cache[key] = rec
        return m, image

    def frame_image(self, v: Variant, time: float, path: int) -> np.ndarray | None:
        """One frame of the variant (raw values), or None if it fails."""
        lib, _ = build_or_reason(source(v))
        if lib is None:
            return None
        run = self._run(lib, v, time, path, 1, self.s.threads)
        return self._image(run.outputs) if run.ok else None

    def _run(self, lib: str, v: Variant, time: float, path: int, repeats: int, threads: int):
        frame = self.s.frame(time, path)
        var, uni = v.pack(values_for(v, frame_values(frame)))
        return self.pool.measure(Job(lib, v.layout, var, uni, repeats=repeats,
                                     warmup=1 if repeats > 1 else 0, threads=threads,
                                     want_outputs=True), self.timeout)

    def _image(self, outputs: np.ndarray) -> np.ndarray:
        return lanes_to_image(outputs, self.s.width, self.s.height)

    def _measure(self, text: str, v: Variant) -> tuple[Measured, np.ndarray | None]:
        lib, reason = build_or_reason(text)
        if lib is None:
            return Measured(False, reason), None
        s = self.s
        main = self._run(lib, v, s.time_frame, s.paths[0], 1, s.threads)
        if not main.ok:
            return Measured(False, f"frame t={s.time_frame:g}: {main.reason}"), None
        frames, reason = self._frames(lib, v, self._image(main.outputs))
        if frames is None:
            return Measured(False, reason), None
        errors, transfer, nan = self._score(frames, v.layout, lambda img, main: img)
        return (Measured(True, None, None, None, errors, transfer, nan),
                frames[(s.paths[0], s.time_frame)])

    def time(self, variants: list[Variant]) -> list[dict | str]:
        """The frame times of the variants, measured side by side: per variant, Measured's
        time fields (frame_ms and frame_ms_threads, the medians of the milliseconds of each
        round in frame_ms_runs and frame_ms_threads_runs, on one thread and on `threads`
        threads), or the reason they could not be timed. One interleaved job on the
        t = time_frame path-1 frame (shd_backend_c InterleavedJob): `repeats` rounds, each
        timed run right after an untimed run of the same program."""
        s = self.s
        if s.time_on == "glsl":
            return self._time_glsl(variants)
        n = s.width * s.height
        entries, where, out = [], [], []
        for v in variants:
            lib, reason = build_or_reason(source(v))
            if lib is None:
                out.append(reason)
                continue
            var, uni = v.pack(values_for(v, frame_values(s.frame(s.time_frame, s.paths[0]))))
            where.append(len(out))
            out.append(None)
            entries += [Timed(lib, v.layout, var, uni, 1), Timed(lib, v.layout, var, uni, s.threads)]
        if not entries:
            return out
        m = self.pool.measure(InterleavedJob(tuple(entries), s.repeats),
                              self.timeout * len(entries))
        for k, i in enumerate(where):
            if not m.ok:
                out[i] = f"timing: {m.reason}"
                continue
            one, many = ([float(x) for x in m.runs[2 * k + j] * n * 1e3] for j in (0, 1))
            out[i] = {"frame_ms": float(np.median(one)), "frame_ms_threads": float(np.median(many)),
                      "frame_ms_runs": one, "frame_ms_threads_runs": many}
        return out

    def _time_glsl(self, variants: list[Variant]) -> list[dict | str]:
        """`time` on the GPU: each variant's t = time_frame path-1 frame drawn as GLSL, rounds
        taking turns (shd_backend_glsl.api.time_frames)."""
        s = self.s
        try:
            runs = time_frames(variants, s.frame(s.time_frame, s.paths[0]), s.repeats)
        except InternalError as e:  # a shader that does not compile fails them all
            runs = [f"timing: {e}"] * len(variants)
        return [r if isinstance(r, str) else {
                "frame_ms": float(np.median(r)), "frame_ms_threads": None, "frame_ms_runs": r,
                "frame_ms_threads_runs": None} for r in runs]

    def _frames(self, lib: str, v: Variant, main: np.ndarray | None = None
                ) -> tuple[dict | None, str | None]:
        """Every held-out frame's image by (path, time), rendered with `threads` threads;
        `main`, if given, is the t = time_frame path-1 frame already rendered."""
        s = self.s
        frames = {}
        for path in s.paths:
            for time in s.times:
                if main is not None and path == s.paths[0] and time == s.time_frame:
                    frames[(path, time)] = main
                    continue
                m = self._run(lib, v, time, path, 1, s.threads)
                if not m.ok:
                    return None, f"frame t={time:g} path {path}: {m.reason}"
                frames[(path, time)] = self._image(m.outputs)
        return frames, None

    def _score(self, frames: dict, layout, post: Callable[[np.ndarray, bool], np.ndarray]
               ) -> tuple[dict[str, float], dict[str, float], int]:
        """Errors of post(frame, is the main frame) against the truths: path 1 by time, the
        other paths averaged by time; and the NaN values of the frames as rendered."""
        s = self.s
        grey = layout.outputs < 3
        errors: dict[str, float] = {}
        transfer: dict[str, list[float]] = {}
        nan = 0
        for (path, time), raw in frames.items():
            truth = self.truth(time, path)
            out = post(raw, path == s.paths[0] and time == s.time_frame)
            err, bad = frame_error(out, truth, grey)
            nan += bad if out is raw else int(np.isnan(raw[..., :1] if grey else raw).sum())
            if path == s.paths[0]:
                errors[f"{time:g}"] = err
            else:
                transfer.setdefault(f"{time:g}", []).append(err)
        return errors, {k: float(np.mean(v)) for k, v in transfer.items()}, nan

    def measure_denoised(self, v: Variant, settings: list,
                         need_image: Callable[[object], bool] = lambda st: True
                         ) -> list[tuple[Measured, float | None, np.ndarray | None]]:
        """The variant's frames denoised at each setting (render/denoise.Setting): per
        setting, the errors, the denoiser's single-threaded ms on the t = time_frame frame
        (minimum of `repeats`), and the denoised main image if need_image(setting); a denoised
        frame's time is the variant's (`time`) plus the denoiser's, which the caller adds.
        The frames are rendered once for all settings; measurements are cached like
        `measure` (a cached one keeps its denoiser time)."""
        text = source(v)
        base_key = source_key(text) + "|" + self.s.key() + "|"
        results: dict = {}
        todo = []
        for st in settings:
            rec = self.cache.get(base_key + st.key())
            if rec is not None and not need_image(st):
                results[st] = (Measured.from_json(rec["measured"]), rec.get("denoise_ms"), None)
            else:
                todo.append(st)
        if todo:
            lib, reason = build_or_reason(text)
            frames, reason = (self._frames(lib, v) if lib is not None else (None, reason))
            if frames is None:
                return [results.get(st, (Measured(False, reason), None, None)) for st in settings]
        for st in todo:
            key = base_key + st.key()
            shown: dict = {}

            def post(img, main, st=st, shown=shown):
                if not main:
                    return denoise(img, st.h, st.h_coarse, st.levels)
                out, shown["seconds"] = timed_denoise(img, st.h, self.s.repeats, st.h_coarse,
                                                      st.levels)
                shown["image"] = out
                return out

            errors, transfer, nan = self._score(frames, v.layout, post)
            image = shown["image"] if need_image(st) else None
            if key in self.cache:  # this run only made the image
                rec = self.cache[key]
                results[st] = (Measured.from_json(rec["measured"]), rec.get("denoise_ms"), image)
                continue
            dn_ms = shown["seconds"] * 1e3
            m = Measured(True, None, None, None, errors, transfer, nan)
            rec = {"key": key, "measured": m.to_json(), "denoise_ms": dn_ms}
            if self.cache_path is not None:
                with self.cache_path.open("a") as fh:
                    fh.write(json.dumps(rec, sort_keys=True) + "\n")
            self.cache[key] = rec
            results[st] = (m, dn_ms, image)
        return [results[st] for st in settings]


def frame_error(image: np.ndarray, truth: np.ndarray, grey: bool) -> tuple[float, int]:
    """§9.2 on a frame; a grey shader counts one channel (its NaN count too)."""
    e = rmse(image[..., :1], truth[..., :1]) if grey else rmse(image, truth)
    return e.rmse, e.nan_count
