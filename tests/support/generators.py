"""Perturbed copies of the fixture CDMs: the inputs the tests feed assess_many and nc3d_many, and
the inbox `python bench/batch.py` runs `rmm batch` over (so the benchmark and the tests see the
same CDMs)."""

from __future__ import annotations

import random
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
FIXTURES = ROOT / "fixtures" / "cdm"
STATE_LINE = re.compile(r"^(\s*[XYZ]\s*=\s*)([-+0-9.eE]+)(.*)$")
VELOCITY_LINE = re.compile(r"^\s*([XYZ])_DOT\s*=\s*([-+0-9.eE]+)")


def perturbed(text: str, rng: random.Random, message_id: str) -> str:
    """`text` with a new MESSAGE_ID and object 2's X/Y/Z moved by up to ±0.3 km, less the part of
    the move along the relative velocity: the written TCA stays the closest approach (moved along
    it, a slow pair's closest approach would be hours away: 0.3 km at 3.5 cm/s is 2.4 h)."""
    lines = text.splitlines()
    vel: list[list[float]] = [[], []]
    k = -1
    for line in lines:
        if line.split("=", 1)[0].strip() == "OBJECT":
            k += 1
        elif (m := VELOCITY_LINE.match(line)) and k >= 0:
            vel[k].append(float(m.group(2)))
    dv = [b - a for a, b in zip(vel[0], vel[1], strict=True)]
    move = [rng.uniform(-0.3, 0.3) for _ in range(3)]
    along = sum(x * y for x, y in zip(move, dv, strict=True)) / sum(y * y for y in dv)
    move = [x - along * y for x, y in zip(move, dv, strict=True)]
    return moved(text, message_id, move)


def moved(text: str, message_id: str, move_km) -> str:
    """`text` with a new MESSAGE_ID and object 2's X, Y, Z moved by move_km (3 values) [km]."""
    out, in_object2, axis = [], False, 0
    for line in text.splitlines():
        key = line.split("=", 1)[0].strip()
        if key == "MESSAGE_ID":
            line = f"MESSAGE_ID = {message_id}"
        elif key == "OBJECT":
            in_object2 = "OBJECT2" in line
        elif in_object2 and (m := STATE_LINE.match(line)):
            line = f"{m.group(1)}{float(m.group(2)) + move_km[axis]:.6f}{m.group(3)}"
            axis += 1
        out.append(line)
    return "\n".join(out) + "\n"


def make_inbox(folder: Path, n: int) -> None:
    rng = random.Random(12345)
    sources = sorted(p for p in FIXTURES.glob("*.kvn"))
    texts = [p.read_text() for p in sources]
    for i in range(n):
        sub = folder / f"{i // 1000:02d}"
        sub.mkdir(parents=True, exist_ok=True)
        (sub / f"cdm_{i:05d}.kvn").write_text(perturbed(texts[i % len(texts)], rng, f"BENCH-{i:05d}"))
