#!/usr/bin/env python3
"""Writes the shipped textured asset: a glTF 2.0 cube (textured_crate.gltf, its geometry in
textured_crate.bin) whose baseColorTexture is an external PNG (textured_crate.png) drawn here.

Every face shows the whole image the right way up: a plank pattern in sRGB with a frame, and an
arrow that points to the image's top row, so a texture that comes out flipped or mirrored shows
at a glance. Python's standard library only (zlib writes the PNG); run it from anywhere:

    python3 scenes/meshes/make_textured_crate.py
"""
import base64
import json
import math
import struct
import zlib
from pathlib import Path

SIZE = 256
HERE = Path(__file__).resolve().parent


def texel(x, y):
    """sRGB code (0-255) of texel (x, y), y = 0 at the top."""
    frame = 18
    if x < frame or y < frame or x >= SIZE - frame or y >= SIZE - frame:
        edge = min(x, y, SIZE - 1 - x, SIZE - 1 - y)
        shade = 70 + 3 * edge
        return (shade, shade // 2 + 20, 25)
    # Arrow: a triangle over a shaft, pointing up, in the middle of the face.
    cx = SIZE / 2
    if 50 <= y < 120 and abs(x - cx) <= (y - 50) * 0.75:
        return (235, 225, 200)
    if 120 <= y < 200 and abs(x - cx) <= 16:
        return (235, 225, 200)
    # Planks: horizontal boards with a grain that varies along them.
    board = (y - frame) // 44
    seam = (y - frame) % 44 < 3
    if seam:
        return (60, 38, 20)
    grain = 0.5 + 0.5 * math.sin(x * 0.11 + board * 1.7 + 3 * math.sin(x * 0.013 + board))
    base = (170 + 25 * (board % 2), 120 + 15 * (board % 3), 70)
    return tuple(int(c * (0.82 + 0.18 * grain)) for c in base)


def write_png(path):
    rows = b"".join(b"\x00" + bytes(c for x in range(SIZE) for c in texel(x, y))
                    for y in range(SIZE))

    def chunk(kind, data):
        body = kind + data
        return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body))

    header = struct.pack(">IIBBBBB", SIZE, SIZE, 8, 2, 0, 0, 0)  # 8-bit RGB.
    srgb = struct.pack(">B", 0)  # sRGB chunk, perceptual intent.
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"sRGB", srgb) +
                     chunk(b"IDAT", zlib.compress(rows, 9)) + chunk(b"IEND", b""))


def cube():
    """24 vertices (4 per face, so each face has its own UVs), 12 triangles, counter-clockwise
    seen from outside. glTF UVs: (0, 0) is the image's top-left corner."""
    faces = [  # (normal, right, up) per face.
        ((0, 0, 1), (1, 0, 0), (0, 1, 0)),
        ((0, 0, -1), (-1, 0, 0), (0, 1, 0)),
        ((1, 0, 0), (0, 0, -1), (0, 1, 0)),
        ((-1, 0, 0), (0, 0, 1), (0, 1, 0)),
        ((0, 1, 0), (1, 0, 0), (0, 0, -1)),
        ((0, -1, 0), (1, 0, 0), (0, 0, 1)),
    ]
    positions, normals, uvs, indices = [], [], [], []
    for normal, right, up in faces:
        base = len(positions)
        for su, sv in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
            positions.append(tuple(0.5 * (n + su * r + sv * u)
                                   for n, r, u in zip(normal, right, up)))
            normals.append(normal)
            uvs.append(((su + 1) / 2, (1 - sv) / 2))  # Up on the face is the image's top.
        indices += [base, base + 1, base + 2, base, base + 2, base + 3]
    return positions, normals, uvs, indices


def write_gltf(gltf_path, bin_path, png_name):
    positions, normals, uvs, indices = cube()
    blob = b"".join(struct.pack("<3f", *p) for p in positions)
    blob += b"".join(struct.pack("<3f", *n) for n in normals)
    blob += b"".join(struct.pack("<2f", *t) for t in uvs)
    index_offset = len(blob)
    blob += b"".join(struct.pack("<H", i) for i in indices)
    blob += b"\x00" * (-len(blob) % 4)
    bin_path.write_bytes(blob)
    n = len(positions)
    document = {
        "asset": {"version": "2.0", "generator": "tilecast scenes/meshes/make_textured_crate.py"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "name": "crate"}],
        "meshes": [{"name": "crate", "primitives": [{
            "attributes": {"POSITION": 0, "NORMAL": 1, "TEXCOORD_0": 2},
            "indices": 3, "material": 0, "mode": 4}]}],
        "materials": [{"name": "planks", "pbrMetallicRoughness": {
            "baseColorTexture": {"index": 0}, "baseColorFactor": [0.9, 0.9, 0.9, 1.0],
            "metallicFactor": 0.0, "roughnessFactor": 0.8}}],
        "textures": [{"sampler": 0, "source": 0}],
        "samplers": [{"magFilter": 9729, "minFilter": 9987, "wrapS": 10497, "wrapT": 10497}],
        "images": [{"uri": png_name}],
        "buffers": [{"uri": bin_path.name, "byteLength": len(blob)}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 12 * n, "target": 34962},
            {"buffer": 0, "byteOffset": 12 * n, "byteLength": 12 * n, "target": 34962},
            {"buffer": 0, "byteOffset": 24 * n, "byteLength": 8 * n, "target": 34962},
            {"buffer": 0, "byteOffset": index_offset, "byteLength": 2 * len(indices),
             "target": 34963},
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": n, "type": "VEC3",
             "min": [-0.5, -0.5, -0.5], "max": [0.5, 0.5, 0.5]},
            {"bufferView": 1, "componentType": 5126, "count": n, "type": "VEC3"},
            {"bufferView": 2, "componentType": 5126, "count": n, "type": "VEC2"},
            {"bufferView": 3, "componentType": 5123, "count": len(indices), "type": "SCALAR"},
        ],
    }
    gltf_path.write_text(json.dumps(document, indent=1) + "\n")


if __name__ == "__main__":
    write_png(HERE / "textured_crate.png")
    write_gltf(HERE / "textured_crate.gltf", HERE / "textured_crate.bin", "textured_crate.png")
    print("wrote", HERE / "textured_crate.gltf")
