#!/usr/bin/env python3
"""Regenerates docs/shapes/gallery.png and docs/shapes/README.md from stdlib/shapes/*.flock.

Every picture is rendered from Flock's own compiled distance function: this script copies
docs/shapes/gallery_render.rs into a throwaway cargo project (default /tmp/flock-gallery) that
depends on the workspace's flock-stdlib and flock-compiler, builds it with the workspace's
target directory (so it shares the build cache), runs it to check and render each shape into a
200 px tile, and then lays the tiles out in a labelled grid with Pillow.

    python3 docs/shapes/gallery.py            # all shapes
    python3 docs/shapes/gallery.py pawn rook  # re-render some tiles, then rebuild the grid
    python3 docs/shapes/gallery.py --compare  # also run each program under fogleman/sdf
                                              # (sdf-fork) and compare distances with Flock's

Needs cargo and Pillow (e.g. the venv /tmp/flock-sdf-venv). The view: orthographic, from the
audience side (-y) 30 degrees to the right and 18 degrees up; the floor z = 0 has 1 m checks.
"""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

from PIL import Image, ImageDraw, ImageFont

HERE = Path(__file__).resolve().parent
REPO = HERE.parent.parent
SHAPES = REPO / "stdlib" / "shapes"
WORK = Path(os.environ.get("FLOCK_GALLERY_DIR", "/tmp/flock-gallery"))
TILES = WORK / "tiles"
TILE = 200
LABEL = 30
COLS = 8

CARGO_TOML = f"""[package]
name = "flock-gallery"
version = "0.1.0"
edition = "2024"

[workspace]

[dependencies]
flock-stdlib = {{ path = "{REPO / 'stdlib'}" }}
flock-compiler = {{ path = "{REPO / 'compiler'}" }}
image = {{ version = "0.25", default-features = false, features = ["png"] }}
"""


def build_and_run(names):
    (WORK / "src").mkdir(parents=True, exist_ok=True)
    (WORK / "Cargo.toml").write_text(CARGO_TOML)
    shutil.copy(HERE / "gallery_render.rs", WORK / "src" / "main.rs")
    if not (WORK / "Cargo.lock").exists():
        shutil.copy(REPO / "Cargo.lock", WORK / "Cargo.lock")
    env = dict(os.environ, CARGO_TARGET_DIR=str(REPO / "target"))
    subprocess.run(["cargo", "build", "--offline", "--manifest-path", str(WORK / "Cargo.toml")], check=True, env=env)
    exe = REPO / "target" / "debug" / "flock-gallery"
    subprocess.run([str(exe), str(SHAPES), str(TILES), *names], check=True)


def font(size):
    for path in ["/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf", "DejaVuSans.ttf"]:
        try:
            return ImageFont.truetype(path, size)
        except OSError:
            pass
    return ImageFont.load_default()


def grid():
    names = sorted(p.stem for p in SHAPES.glob("*.flock"))
    report = {}
    for line in (TILES / "report.jsonl").read_text().splitlines():
        try:
            r = json.loads(line)
            report[r["name"]] = r
        except (json.JSONDecodeError, KeyError):
            pass
    rows = (len(names) + COLS - 1) // COLS
    sheet = Image.new("RGB", (COLS * TILE, rows * (TILE + LABEL)), "white")
    draw = ImageDraw.Draw(sheet)
    big, small = font(15), font(11)
    lines = []
    for i, name in enumerate(names):
        x, y = (i % COLS) * TILE, (i // COLS) * (TILE + LABEL)
        tile = TILES / f"{name}.png"
        r = report.get(name, {})
        if tile.exists() and "error" not in r:
            sheet.paste(Image.open(tile).convert("RGB"), (x, y))
        else:
            draw.rectangle([x, y, x + TILE - 1, y + TILE - 1], fill=(255, 220, 220))
            draw.text((x + 8, y + 90), "does not compile" if "error" in r else "not rendered", fill="red", font=big)
        draw.text((x + 6, y + TILE + 1), name, fill="black", font=big)
        if "size" in r:
            w, d, h = r["size"]
            draw.text((x + 6, y + TILE + 17), f"{w:.1f} x {d:.1f} x {h:.1f} m", fill=(90, 90, 90), font=small)
            lines.append(f"{name:16} {w:.1f} x {d:.1f} x {h:.1f} m  lowest z {r['minz']:.2f}  area {r['area']:.0f} m2  {'; '.join(r['problems']) or 'ok'}")
        else:
            lines.append(f"{name:16} ERROR {r.get('error', 'not rendered')}")
    sheet.quantize(colors=256, method=Image.Quantize.MEDIANCUT).save(HERE / "gallery.png", optimize=True)
    write_index(names)
    print("\n".join(lines))
    print(f"wrote {HERE / 'gallery.png'} ({len(names)} shapes)")


def write_index(names):
    """docs/shapes/README.md: the table of shapes, from each file's header."""
    rows = []
    for name in names:
        head = (SHAPES / f"{name}.flock").read_text().splitlines()[:3]
        title, _, desc = head[0][2:].partition(": ")
        size = head[1].split("about ", 1)[1].split(" m (", 1)[0]
        drones = head[1].rsplit("drones: ", 1)[1]
        rows.append(f"| [`{name}`](../../stdlib/shapes/{name}.flock) | {title} | {desc} | {size} | {drones} |")
    text = f"""# The shape library

{len(names)} ready-made shapes in Flock's shape language, one program per file in
[`stdlib/shapes/`](../../stdlib/shapes/). Coordinates are flight coordinates: metres, z up, the
origin at the centre of the flight area's floor. Every shape is a bounded, closed solid about 2-5 m
across, centred on the z axis (the tetrahedron by its centroid), with its lowest point about 0.5 m above the floor; shapes with a
front face the audience on the -y side. Each file starts with a header:

```
# <Title>: <description>
# size: about W x D x H m (fits 64 drones at 0.3 m spacing); drones: <min>-<max>
# resize: change S below (the base stays 0.5 m above the floor)
from sdf import *
```

`drones` is a range: below the minimum the shape is hard to recognise; the maximum is the most
drones for which the runtime's default distribution (seed 0) kept every pair at least 0.3 m
apart, trying 64, 100, 150, 200, 250, 300, 400 and 500 (thin parts such as masts, sails and
table tops limit it). To resize a shape, change
`S` (a uniform scale about the floor point under it). The files are in canonical form
(`flockc fmt --check stdlib/shapes/*.flock`). Apart from the text shapes, the
programs are also valid [fogleman/sdf](https://github.com/fogleman/sdf) Python and give the same
distances there
(checked by `gallery.py --compare`; Flock's `orient`/`rotate_to` turn the right way, which none
of these shapes depends on).

![gallery](gallery.png)

Regenerate the gallery (renders every shape from Flock's own compiled distance function):

```
python3 docs/shapes/gallery.py             # needs cargo and Pillow, e.g. /tmp/flock-sdf-venv/bin/python
python3 docs/shapes/gallery.py pawn rook   # re-render only some tiles
python3 docs/shapes/gallery.py --compare   # also compare with fogleman/sdf (needs sdf-fork, numpy)
```

| file | name | description | size W x D x H (m) | drones |
|---|---|---|---|---|
""" + "\n".join(rows) + "\n"
    (HERE / "README.md").write_text(text)


# Flock's deliberate differences from sdf-fork 0.1.1, so that the comparison is like for like:
# orient/rotate_to turn the right way, tetrahedron(r) honours r, and mirror exists.
SHIM = """
import numpy as _np
from sdf import d3 as _d3

def _unit(v):
    v = _np.array(v, dtype=float)
    return v / _np.linalg.norm(v)

def rotate_to(other, a, b):
    a = _unit(a)
    b = _unit(b)
    d = _np.dot(b, a)
    if d >= 1 - 1e-12:
        return other
    if d <= -1 + 1e-12:
        return _d3.rotate(other, _np.pi, _d3._perpendicular(a))
    return _d3.rotate(other, _np.arccos(d), _unit(_np.cross(a, b)))
rotate_to = _d3.op3(rotate_to)
_d3.rotate_to = rotate_to

def mirror(other, normal=(1, 0, 0), point=(0, 0, 0)):
    n = _unit(normal)
    q = _np.array(point, dtype=float)
    def f(p):
        return other(p - 2 * ((p - q) @ n)[:, None] * n)
    return f
mirror = _d3.op3(mirror)

def tetrahedron(r):
    def f(p):
        x, y, z = p[:, 0], p[:, 1], p[:, 2]
        return (_np.maximum(_np.abs(x + y) - z, _np.abs(x - y) + z) - r) / _np.sqrt(3)
    return f
tetrahedron = _d3.sdf3(tetrahedron)
"""


def compare(names):
    import numpy as np

    worst = []
    for path in sorted(SHAPES.glob("*.flock")):
        name = path.stem
        if names and name not in names:
            continue
        samples = TILES / f"{name}.samples"
        if not samples.exists():
            continue
        data = np.loadtxt(samples, ndmin=2)
        src = path.read_text().replace("from sdf import *", "from sdf import *\n" + SHIM, 1)
        env = {}
        try:
            exec(compile(src, str(path), "exec"), env)
            d = env["f"](data[:, :3]).reshape(-1)
        except Exception as e:  # noqa: BLE001 - report any failure of the reference
            print(f"{name:16} fogleman/sdf fails: {type(e).__name__}: {e}")
            continue
        err = float(np.max(np.abs(d - data[:, 3])))
        worst.append((err, name))
        print(f"{name:16} max |flock - fogleman| = {err:.2e}{'   <-- differs' if err > 1e-4 else ''}")
    return worst


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    build_and_run(args)
    grid()
    if "--compare" in sys.argv:
        compare(args)
