#!/usr/bin/env python3
"""Writes the seed corpus of every fuzz target into tests/fuzz/corpus/<target>/.

Run from anywhere: python3 tests/fuzz/make_seeds.py. Proto requests are encoded from text
format with protoc (protobuf-compiler, already a build dependency), so the seeds follow the
.proto files. The output is committed; rerun this after changing a request or a format.
"""
import base64
import hashlib
import json
import os
import pathlib
import shutil
import struct
import subprocess

ROOT = pathlib.Path(__file__).resolve().parents[2]
CORPUS = ROOT / "tests" / "fuzz" / "corpus"


def write(target, name, data):
    folder = CORPUS / target
    folder.mkdir(parents=True, exist_ok=True)
    (folder / name).write_bytes(data if isinstance(data, bytes) else data.encode())


def encode(message, text):
    return subprocess.run(
        ["protoc", f"--encode=tilecast.v1.{message}" if "." not in message else f"--encode={message}",
         f"-I{ROOT / 'proto'}", "-I/usr/include", "tilecast/v1/render_service.proto",
         "tilecast/v1/worker_service.proto", "tilecast/v1/errors.proto", "google/protobuf/timestamp.proto",
         "google/protobuf/duration.proto"],
        input=text.encode(), capture_output=True, check=True).stdout


def frames(*messages):
    return b"".join(struct.pack("<H", len(m)) + m for m in messages)


TRI_OBJ = "mtllib tri.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nusemtl red\nf 1//1 2//1 3//1\n"
QUAD_OBJ = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\nf -1 -2 -3\n"
TRI_PLY = ("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
           "property float z\nelement face 1\nproperty list uchar int vertex_indices\n"
           "end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")


def binary_ply():
    header = ("ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n"
              "property float y\nproperty float z\nelement face 1\n"
              "property list uchar int vertex_indices\nend_header\n").encode()
    body = struct.pack("<9f", 0, 0, 0, 1, 0, 0, 0, 1, 0) + struct.pack("<B3i", 3, 0, 1, 2)
    return header + body


def ascii_stl():
    return ("solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n"
            "vertex 0 1 0\nendloop\nendfacet\nendsolid t\n")


def binary_stl():
    return (b"\0" * 80 + struct.pack("<I", 1) + struct.pack("<12f", 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 0)
            + b"\0\0")


def gltf_triangle(uri):
    return {"asset": {"version": "2.0"}, "scenes": [{"nodes": [0]}], "scene": 0,
            "nodes": [{"mesh": 0, "matrix": [1, 0, 0, 0, 0, 0, -1, 0, 0, 1, 0, 0, 0, 0, 0, 1]}],
            "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
            "buffers": [{"byteLength": 42, **({"uri": uri} if uri else {})}],
            "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 36},
                            {"buffer": 0, "byteOffset": 36, "byteLength": 6}],
            "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
                           "min": [0, 0, 0], "max": [1, 1, 0]},
                          {"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"}]}


TRI_BUFFER = struct.pack("<9f", 0, 0, 0, 1, 0, 0, 0, 1, 0) + struct.pack("<3H", 0, 1, 2)


def glb(document, binary):
    text = json.dumps(document).encode()
    text += b" " * (-len(text) % 4)
    binary += b"\0" * (-len(binary) % 4)
    chunks = struct.pack("<II", len(text), 0x4E4F534A) + text
    if binary:
        chunks += struct.pack("<II", len(binary), 0x004E4942) + binary
    return struct.pack("<III", 0x46546C67, 2, 12 + len(chunks)) + chunks


def main():
    shutil.rmtree(CORPUS, ignore_errors=True)
    # scene_json: the shipped scenes and small ones using the target's own tri.obj / tri.ply.
    for scene in sorted((ROOT / "scenes").glob("*.json")):
        write("scene_json", scene.name, scene.read_bytes())
    write("scene_json", "files_and_groups.json", json.dumps({
        "camera": {"eye": [0, 0, 3], "look_at": [0, 0, 0], "up": [0, 1, 0], "vfov_deg": 45},
        "image": {"width": 8, "height": 8}, "render": {"spp": 1, "max_depth": 2},
        "materials": {"white": {"diffuse": 0.8}},
        "lights": [{"type": "point", "position": [0, 2, 2], "intensity": 1},
                   {"type": "spot", "position": [0, 2, 0], "direction": [0, -1, 0],
                    "intensity": 1, "angle_deg": 30}],
        "objects": [{"type": "mesh", "file": "tri.obj"},
                    {"type": "group", "transform": {"scale": [1, 2, 1]}, "children": [
                        {"type": "mesh", "file": "tri.ply", "material": "white",
                         "transform": {"rotate": {"axis": [0, 1, 0], "degrees": 90}}}]},
                    {"type": "mesh", "material": "white", "positions": [[0, 0, 0], [1, 0, 0], [0, 1, 0]],
                     "triangles": [[0, 1, 2]], "normals": [[0, 0, 1], [0, 0, 1], [0, 0, 1]]}]}))
    write("scene_json", "appearance.json", json.dumps({
        "camera": {"eye": [0, 1, 3], "look_at": [0, 0, 0], "vfov_deg": 45},
        "image": {"width": 8, "height": 8},
        "render": {"spp": 2, "max_depth": 1,
                   "filter": {"type": "mitchell", "radius": 2, "b": 0, "c": 0.5}},
        "materials": {"floor": {"diffuse_texture": {"type": "checker", "mapping": "object",
                                                    "scale": 2, "colors": [0.9, [0.1, 0.2, 0.3]]}},
                      "skin": {"diffuse_texture": {"type": "checker", "scale": 4}},
                      "picture": {"diffuse_texture": {"type": "image", "file": "tri.obj",
                                                      "color_space": "linear", "wrap": "mirror",
                                                      "scale": 2, "factor": [0.5, 0.6, 0.7]}}},
        "lights": [{"type": "directional", "direction": [0, -1, 0], "intensity": 3.14}],
        "objects": [{"type": "mesh", "material": "skin", "positions": [[0, 0, 0], [1, 0, 0], [0, 1, 0]],
                     "triangles": [[0, 1, 2]], "uvs": [[0, 0], [1, 0], [0, 1]], "normals": "smooth",
                     "crease_angle_deg": 30},
                    {"type": "mesh", "file": "tri.obj", "normals": "flat", "material": "floor"},
                    {"type": "sphere", "center": [0, 0, 0], "radius": 0.5, "material": "skin"}]}))
    # mesh_<format>: tiny valid files of each format.
    write("mesh_obj", "tri.obj", TRI_OBJ)
    write("mesh_obj", "quad.obj", QUAD_OBJ)
    write("mesh_obj", "cornell_box.obj", (ROOT / "scenes/meshes/CornellBox-Original.obj").read_bytes())
    write("mesh_ply", "tri_ascii.ply", TRI_PLY)
    write("mesh_ply", "tri_binary.ply", binary_ply())
    write("mesh_stl", "tri_ascii.stl", ascii_stl())
    write("mesh_stl", "tri_binary.stl", binary_stl())
    write("mesh_gltf", "box_embedded.gltf",
          (ROOT / "tests/scene/fixtures/khronos_Box_embedded.gltf").read_bytes())
    data_uri = "data:application/octet-stream;base64," + base64.b64encode(TRI_BUFFER).decode()
    write("mesh_gltf", "tri_node_matrix.gltf", json.dumps(gltf_triangle(data_uri)))
    write("mesh_glb", "tri.glb", glb(gltf_triangle(None), TRI_BUFFER))
    # scene_dependencies: byte 0 picks OBJ, glTF, GLB or the scene JSON (the fuzzer's folder
    # has a.mtl, buf.bin and "tex/img 1.png").
    write("scene_dependencies", "obj_mtllib", b"\0" + b"mtllib a.mtl\nmtllib missing.mtl\nv 0 0 0\n")
    gltf_refs = gltf_triangle("buf.bin")
    gltf_refs["images"] = [{"uri": "tex/img%201.png"}, {"uri": "data:image/png;base64,AAAA"}]
    write("scene_dependencies", "gltf_uris", b"\1" + json.dumps(gltf_refs).encode())
    write("scene_dependencies", "glb_uris", b"\2" + glb(gltf_refs, b""))
    write("scene_dependencies", "scene_groups", b"\3" + json.dumps({"objects": [
        {"type": "mesh", "file": "a.mtl"},
        {"type": "group", "children": [{"type": "mesh", "file": "./buf.bin"},
                                       {"type": "mesh", "file": "tex/img 1.png"}]}]}).encode())
    # bundle_path: accepted and rejected spellings.
    for i, path in enumerate(["scene.json", "meshes/cow.obj", "a//b/", "../x", "a/../../b",
                              "/etc/passwd", "a\\b", "./a", "a/.", "..."]):
        write("bundle_path", f"path{i}", path)
    # tile_codec: byte 0 bit 0 picks float16; the rest is pixels.
    floats = struct.pack("<8f", 0.0, -0.0, 1.0, 0.5, 1e-8, 70000.0, float("inf"), float("nan"))
    write("tile_codec", "float32", b"\0" + floats)
    write("tile_codec", "float16", b"\1" + floats)
    write("tile_codec", "float16_halves", b"\3" + struct.pack("<8H", 0, 0x8000, 0x3C00, 0x7BFF,
                                                               0x0001, 0x7C00, 0xFC00, 0x7E00))
    # wire: byte 0 picks the message (see wire_fuzzer.cpp).
    write("wire", "pixel_rect", b"\0" + encode("PixelRect", "x0: 1 y0: 2 x1: 33 y1: 34"))
    write("wire", "ray_stats", b"\1" + encode("RayStats", "primary_rays: 10 shadow_rays: 20 "
                                              "secondary_rays: 3 clamped_samples: 1"))
    write("wire", "render_settings", b"\2" + encode(
        "RenderSettings", "width: 64 height: 48 spp: 4 max_depth: 5 light_samples: 2 seed: 7"))
    write("wire", "enums", b"\3" + struct.pack("<3i", 2, 1, 3))
    write("wire", "timestamp", b"\4" + encode("google.protobuf.Timestamp",
                                              "seconds: 1700000000 nanos: 5"))
    write("wire", "duration", b"\5" + encode("google.protobuf.Duration", "seconds: 3 nanos: 7"))
    write("wire", "status_plain", b"\6" + struct.pack("<i", 14) + b"\5" + b"hello")
    info = encode("ErrorInfo", 'reason: "DRAINING" domain: "tilecast"')
    escaped = "".join(f"\\{b:03o}" for b in info)
    details = encode("RpcStatus", 'code: 14 message: "draining" details { type_url: '
                     f'"type.googleapis.com/google.rpc.ErrorInfo" value: "{escaped}" }}')
    write("wire", "status_reason", b"\6" + struct.pack("<i", 14) + b"\x08" + b"draining" + details)
    # coordinator_rpc: byte 0 picks the RPC (see coordinator_rpc_fuzzer.cpp).
    scene = b'{"stand-in": true}'
    digest = hashlib.sha256(scene).hexdigest()
    bundle = (f'bundle {{ scene_path: "scene.json" files {{ path: "scene.json" digest: "{digest}" '
              f'size_bytes: {len(scene)} }} }}')
    write("coordinator_rpc", "find_missing", b"\0" + encode(
        "FindMissingBlobsRequest", f'digests: "{digest}" digests: "{"0" * 64}"'))
    write("coordinator_rpc", "upload", b"\1" + frames(encode(
        "UploadBlobRequest", f'digest: "{digest}" size_bytes: {len(scene)} data: "{{\\"stand-in\\": true}}"')))
    write("coordinator_rpc", "submit", b"\2" + encode(
        "SubmitJobRequest", bundle + ' settings { width: 64 height: 48 spp: 1 max_depth: 1 } '
        'tile_size: 16 priority: 5 format: IMAGE_FORMAT_PNG label: "seed" quality: "draft" '
        'tile_precision: TILE_PRECISION_FLOAT16'))
    write("coordinator_rpc", "submit_preset", b"\2" + encode(
        "SubmitJobRequest", bundle + ' settings { width: 16 height: 16 } quality: "final" '
        'format: IMAGE_FORMAT_EXR'))
    two_files = (f'bundle {{ scene_path: "scene.json" files {{ path: "scene.json" digest: "{digest}" '
                 f'size_bytes: {len(scene)} }} files {{ path: "meshes/a.obj" digest: "{digest}" '
                 f'size_bytes: {len(scene)} }} }}')
    write("coordinator_rpc", "submit_two_files", b"\2" + encode(
        "SubmitJobRequest", two_files + ' settings { width: 40 height: 30 spp: 2 max_depth: 3 '
        'light_samples: 1 seed: 9 } format: IMAGE_FORMAT_TIFF'))
    write("coordinator_rpc", "watch", b"\3" + encode(
        "WatchJobRequest", 'job_id: "job-000001" include_tiles: true interval_ms: 20'))
    write("coordinator_rpc", "get", b"\4" + encode("GetJobRequest", 'job_id: "job-000001"'))
    write("coordinator_rpc", "list", b"\5" + encode("ListJobsRequest", "states: JOB_STATE_RUNNING"))
    write("coordinator_rpc", "cancel", b"\6" + encode("CancelJobRequest", 'job_id: "job-000002"'))
    write("coordinator_rpc", "fetch_image", b"\7" + encode("FetchImageRequest", 'job_id: "job-000001"'))
    write("coordinator_rpc", "list_workers", b"\x08")
    register = encode("AttachRequest", 'register { name: "fuzz" threads: 2 max_in_flight: 4 protocol_version: 1 }')
    write("coordinator_rpc", "attach", b"\x09" + frames(
        register, encode("AttachRequest", "heartbeat { }"),
        encode("AttachRequest", 'results { results { job_id: "job-000001" tile_index: 0 '
               'rect { x0: 0 y0: 0 x1: 1 y1: 1 } rgba: "0123456789abcdef" } }'),
        encode("AttachRequest", 'return_tiles { tiles { job_id: "job-000001" tile_index: 1 } }'),
        encode("AttachRequest", 'job_failure { job_id: "job-000003" message: "scene broke" }'),
        encode("AttachRequest", "drain { }")))
    write("coordinator_rpc", "fetch_blob", b"\x0a" + encode("FetchBlobRequest", f'digest: "{digest}"'))


if __name__ == "__main__":
    main()
