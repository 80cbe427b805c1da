#!/usr/bin/env python3
"""Writes scenarios/textures/clutter.png: the cluttered wall of
scenarios/rendered_clutter.yaml (docs/rendered_camera.md, "A textured wall").

A grey 8-bit PNG of 384 x 288 texels (printed at 2.4 x 1.8 m: 6.25 mm per
texel, about 3.4 px at 1.3 m with fx 700) drawn from a fixed seed, so the file
in the repository is reproducible byte for byte:

  - a mid-grey wall with a low-frequency shading (light falling off),
  - 60 filled rectangles of random grey, some rotated (posters, boxes,
    shelves: straight edges and dark quadrilaterals, the candidates a
    marker detector has to reject),
  - 30 dark or light line segments (cables, frames), 25 discs (blobs),
  - a checker patch and a few small black-on-white squares (marker-like
    texture: black borders around white cells).

Pure Python (zlib only): no numpy or OpenCV needed to regenerate it.

  python3 tools/make_clutter_texture.py [OUT.png]
"""
import math
import random
import struct
import sys
import zlib

WIDTH, HEIGHT, SEED = 384, 288, 20261218


def png(path, pixels):
    raw = b"".join(b"\x00" + bytes(pixels[y * WIDTH:(y + 1) * WIDTH]) for y in range(HEIGHT))

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    header = struct.pack(">IIBBBBB", WIDTH, HEIGHT, 8, 0, 0, 0, 0)  # 8-bit grey
    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(raw, 9)) +
                chunk(b"IEND", b""))


def fill_polygon(img, poly, value):
    """Scan-line fill of a convex polygon (list of (x, y)), texel centres at +0.5."""
    ys = [p[1] for p in poly]
    for y in range(max(0, int(min(ys))), min(HEIGHT, int(max(ys)) + 1)):
        yc = y + 0.5
        xs = []
        for (x0, y0), (x1, y1) in zip(poly, poly[1:] + poly[:1]):
            if (y0 <= yc < y1) or (y1 <= yc < y0):
                xs.append(x0 + (yc - y0) * (x1 - x0) / (y1 - y0))
        if len(xs) < 2:
            continue
        for x in range(max(0, int(math.ceil(min(xs) - 0.5))), min(WIDTH, int(math.floor(max(xs) - 0.5)) + 1)):
            img[y * WIDTH + x] = value


def rect(cx, cy, w, h, angle):
    c, s = math.cos(angle), math.sin(angle)
    return [(cx + c * dx - s * dy, cy + s * dx + c * dy) for dx, dy in
            ((-w / 2, -h / 2), (w / 2, -h / 2), (w / 2, h / 2), (-w / 2, h / 2))]


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else "scenarios/textures/clutter.png"
    rng = random.Random(SEED)
    img = [0] * (WIDTH * HEIGHT)
    for y in range(HEIGHT):
        for x in range(WIDTH):
            shade = 0.85 + 0.15 * math.cos(2 * math.pi * (x / WIDTH - 0.3)) * math.cos(math.pi * (y / HEIGHT - 0.4))
            img[y * WIDTH + x] = int(120 * shade)
    for _ in range(60):
        w, h = rng.uniform(8, 90), rng.uniform(8, 70)
        angle = 0.0 if rng.random() < 0.5 else rng.uniform(-0.6, 0.6)
        fill_polygon(img, rect(rng.uniform(0, WIDTH), rng.uniform(0, HEIGHT), w, h, angle), rng.randint(10, 245))
    for _ in range(30):
        x0, y0 = rng.uniform(0, WIDTH), rng.uniform(0, HEIGHT)
        length, angle, width = rng.uniform(20, 200), rng.uniform(0, math.pi), rng.uniform(1, 4)
        cx, cy = x0 + 0.5 * length * math.cos(angle), y0 + 0.5 * length * math.sin(angle)
        fill_polygon(img, rect(cx, cy, length, width, angle), rng.choice((15, 30, 220, 240)))
    for _ in range(25):
        cx, cy, r, value = rng.uniform(0, WIDTH), rng.uniform(0, HEIGHT), rng.uniform(3, 18), rng.randint(10, 245)
        fill_polygon(img, [(cx + r * math.cos(a * math.pi / 12), cy + r * math.sin(a * math.pi / 12)) for a in range(24)],
                     value)
    x0, y0 = rng.randint(20, 100), rng.randint(180, 240)  # a checker patch, lower left
    for j in range(6):
        for i in range(8):
            fill_polygon(img, rect(x0 + 5 * i + 2.5, y0 + 5 * j + 2.5, 5, 5, 0.0), 20 if (i + j) % 2 else 235)
    for _ in range(6):  # marker-like squares: a black border around white cells
        cx, cy, side = rng.uniform(20, WIDTH - 20), rng.uniform(20, HEIGHT - 20), rng.uniform(8, 16)
        angle = rng.uniform(-0.4, 0.4)
        fill_polygon(img, rect(cx, cy, side, side, angle), 12)
        fill_polygon(img, rect(cx, cy, side * 0.6, side * 0.6, angle), 235)
        fill_polygon(img, rect(cx, cy, side * 0.2, side * 0.2, angle), 12)
    png(out, img)


if __name__ == "__main__":
    main()
