"""The shd standard library: the .shd modules that `import "name";` loads (NAME.shd here,
geometry/ and parallax/ for the scenes). This file only makes the folder a Python package
(`shd_stdlib`), so that an installed shd carries the modules as its package data."""
from pathlib import Path

DIR = Path(__file__).resolve().parent
