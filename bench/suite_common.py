"""The benchmark suite's combinations (docs/benchmark.md) and where their results live.

A combination is one (base shader, parallax, geometry) triple, written `bricks_none@plane`
as in docs/benchmark.md; its result directory is `OUT/bricks-plane-none` (what `shd tune -o`
wrote). Shared by bench/suite.py (tuning), bench/suite_transfer.py and the summary scripts.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SHADERS = ("bricks", "checkerboard", "circles", "color_circles", "fire", "quadratic_sine",
           "zigzag")
PARALLAX = ("none", "bumps", "ripples")
GEOMETRIES = ("plane", "sphere", "saddle")
# The shader/parallax pairs of the paper's Figures 1 and 5 (bricks is Figure 1), which its
# Figure 7 shows again on the curved geometries.
FIGURE5 = (("bricks", "none"), ("checkerboard", "ripples"), ("circles", "none"),
           ("color_circles", "bumps"), ("fire", "bumps"), ("quadratic_sine", "ripples"),
           ("zigzag", "ripples"))


@dataclass(frozen=True, order=True)
class Combo:
    shader: str
    parallax: str
    geometry: str

    @property
    def name(self) -> str:
        return f"{self.shader}_{self.parallax}@{self.geometry}"

    @property
    def slug(self) -> str:
        return f"{self.shader}-{self.geometry}-{self.parallax}"

    @property
    def source(self) -> Path:
        return ROOT / "examples" / f"{self.shader}.shd"

    @classmethod
    def parse(cls, text: str) -> "Combo":
        """`bricks_none@plane`; raises ValueError with a readable message."""
        base, at, geometry = text.partition("@")
        shader, _, parallax = base.rpartition("_")
        if not at or shader not in SHADERS or parallax not in PARALLAX \
                or geometry not in GEOMETRIES:
            raise ValueError(f"'{text}' is not a combination: write SHADER_PARALLAX@GEOMETRY, "
                             f"with SHADER in {', '.join(SHADERS)}, PARALLAX in "
                             f"{', '.join(PARALLAX)} and GEOMETRY in {', '.join(GEOMETRIES)}")
        return cls(shader, parallax, geometry)


def named_set(name: str) -> list[Combo]:
    """plane: the 21 plane programs; figure7: the Figure 5 pairs on sphere and saddle;
    all: the 63 programs."""
    if name == "plane":
        return [Combo(s, p, "plane") for s in SHADERS for p in PARALLAX]
    if name == "figure7":
        return [Combo(s, p, g) for g in ("sphere", "saddle") for s, p in FIGURE5]
    if name == "all":
        return [Combo(s, p, g) for g in GEOMETRIES for s in SHADERS for p in PARALLAX]
    raise ValueError(f"unknown set '{name}' (plane, figure7, all)")


SETS = ("plane", "figure7", "all")


def load_result(out: Path, combo: Combo) -> dict | None:
    """The combination's frontier.json, or None when it has not finished."""
    path = out / combo.slug / "frontier.json"
    if not path.is_file():
        return None
    return json.loads(path.read_text())


def finished(out: Path) -> list[tuple[Combo, dict]]:
    """Every finished combination under OUT, in suite order."""
    rows = []
    for d in sorted(out.iterdir()) if out.is_dir() else []:
        if not (d / "frontier.json").is_file():
            continue
        data = json.loads((d / "frontier.json").read_text())
        combo = Combo(Path(data["shader"]).stem, data["scene"]["parallax"],
                      data["scene"]["geometry"])
        if combo.shader in SHADERS:
            rows.append((combo, data))
    order = {c: i for i, c in enumerate(named_set("all"))}
    return sorted(rows, key=lambda cd: order.get(cd[0], len(order)))
