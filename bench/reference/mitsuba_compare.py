#!/usr/bin/env python3
"""Render the same scenes in tilecast and Mitsuba 3; report error and time side by side.

Usage (one line; needs `pip install mitsuba numpy` in the Python that runs it):
    nice python3 bench/reference/mitsuba_compare.py --tilecast build/client/tilecast --out bench/results/mitsuba

A bench tool, not a test: nothing in the build or the test suite needs it or Mitsuba.

What it does, per scene:
  * tilecast: `tilecast render SCENE.json -o X.exr --size WxH --spp N` (box filter), wall time of
    the whole CLI process (it starts its own coordinator and workers), median of --runs runs;
  * Mitsuba 3 (`path` integrator, max_depth=2: camera -> surface -> emitter, i.e. direct light
    only, which is what a Whitted ray caster computes for diffuse surfaces), box pixel filter
    (radius 0.5 = tilecast's one-pixel box): timed at the same spp (median of --runs runs, scene
    load + render), plus one converged reference at --ref-spp that the errors are taken against;
  * relMSE, RMSE and PSNR of tilecast against the reference, and the same for Mitsuba at the
    matched spp (the noise floor at that sample count), the ratio of image means
    tilecast/Mitsuba per channel, and a mirror check (error against the reference flipped left-
    right and upside-down must be far larger than against the reference as it is);
  * PNGs [tilecast | Mitsuba reference | signed relative difference] and a CSV under --out.

Scenes: the analytic ones are written from ONE Python description (SCENES below) into both a
tilecast scene JSON and a Mitsuba scene dict, so the two cannot drift. The Cornell box is the
shipped scenes/cornell_box.json, rendered as shipped by tilecast; its Mitsuba twin is built from
the same JSON and OBJ/MTL (see cornell_mitsuba()).
"""

import argparse
import csv
import json
import math
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

try:
    import mitsuba as mi
except ImportError:  # pragma: no cover - bench tool
    sys.exit("mitsuba_compare.py needs Mitsuba 3: pip install mitsuba numpy")

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

# ----------------------------------------------------------------------------------------------
# One description per analytic scene. Materials are diffuse only (Lambert rho/pi in both).
# Deliberately asymmetric (big red sphere right, small blue one left and nearer, light up left)
# so that a mirrored or flipped image shows up in the mirror check.

_GEOMETRY = {
    "camera": {"eye": [0.0, 1.6, 5.0], "look_at": [0.0, 0.6, 0.0], "up": [0, 1, 0],
               "vfov_deg": 40.0},
    "materials": {
        "floor": [0.7, 0.7, 0.7],
        "red": [0.8, 0.15, 0.1],
        "blue": [0.1, 0.2, 0.8],
    },
    "quads": [  # corner + edge_u + edge_v
        {"corner": [-4.0, 0.0, 3.0], "edge_u": [8.0, 0.0, 0.0], "edge_v": [0.0, 0.0, -7.0],
         "material": "floor"},
    ],
    "spheres": [
        {"center": [0.7, 0.8, 0.0], "radius": 0.8, "material": "red"},
        {"center": [-1.0, 0.4, 1.0], "radius": 0.4, "material": "blue"},
    ],
}

SCENES = {
    "analytic_point": dict(_GEOMETRY, lights=[
        {"type": "point", "position": [-2.0, 4.0, 2.0], "intensity": [30.0, 30.0, 30.0]},
    ]),
    "analytic_area": dict(_GEOMETRY, lights=[
        # One-sided, emits towards edge_u x edge_v = (0, -1, 0) * area: downwards.
        {"type": "area", "corner": [-2.5, 3.5, 0.5], "edge_u": [1.0, 0.0, 0.0],
         "edge_v": [0.0, 0.0, 1.0], "radiance": [10.0, 10.0, 10.0], "samples": 16},
    ]),
}


def to_tilecast(desc):
    """The tilecast scene JSON of one description."""
    lights = []
    for light in desc["lights"]:
        if light["type"] == "point":
            # color * intensity = radiant intensity I (W/sr), as Mitsuba's `intensity`.
            lights.append({"type": "point", "position": light["position"],
                           "color": light["intensity"], "intensity": 1.0})
        elif light["type"] == "area":
            lights.append({"type": "area", "color": light["radiance"], "intensity": 1.0,
                           "corner": light["corner"], "edge_u": light["edge_u"],
                           "edge_v": light["edge_v"], "samples": light["samples"]})
    objects = []
    for q in desc["quads"]:
        c, u, v = (np.array(q[k], float) for k in ("corner", "edge_u", "edge_v"))
        objects.append({"type": "mesh", "material": q["material"],
                        "positions": [list(c), list(c + u), list(c + u + v), list(c + v)],
                        "triangles": [[0, 1, 2], [0, 2, 3]]})
    for s in desc["spheres"]:
        objects.append({"type": "sphere", "center": s["center"], "radius": s["radius"],
                        "material": s["material"]})
    cam = desc["camera"]
    return {
        "camera": {"eye": cam["eye"], "look_at": cam["look_at"], "up": cam["up"],
                   "vfov_deg": cam["vfov_deg"]},
        "render": {"spp": 16, "max_depth": 5},
        "background": [0, 0, 0],
        "materials": {name: {"diffuse": rgb} for name, rgb in desc["materials"].items()},
        "lights": lights,
        "objects": objects,
    }


def _quad_to_world(corner, edge_u, edge_v):
    """Mitsuba's rectangle ([-1,1]^2, normal +z) onto corner + [0,1] edge_u + [0,1] edge_v,
    with +z along edge_u x edge_v (the side a tilecast area light emits towards)."""
    c, u, v = (np.array(x, float) for x in (corner, edge_u, edge_v))
    n = np.cross(u, v)
    n /= np.linalg.norm(n)
    centre = c + 0.5 * u + 0.5 * v
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = 0.5 * u, 0.5 * v, n, centre
    return mi.ScalarTransform4f(m.tolist())


def _twosided(rgb):
    # tilecast shades both sides of every surface; Mitsuba's diffuse is one-sided.
    return {"type": "twosided",
            "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": list(rgb)}}}


def _camera(cam, width, height, spp):
    return {
        "type": "perspective", "fov_axis": "y", "fov": cam["vfov_deg"],
        "to_world": mi.ScalarTransform4f().look_at(origin=cam["eye"], target=cam["look_at"],
                                                   up=cam["up"]),
        "sampler": {"type": "independent", "sample_count": spp},
        "film": {"type": "hdrfilm", "width": width, "height": height,
                 "rfilter": {"type": "box"}, "pixel_format": "rgb"},
    }


def _integrator():
    # max_depth=2: emission seen directly + one bounce of direct light (emitter sampling and
    # BSDF sampling, MIS-combined). No indirect diffuse: what a Whitted caster computes.
    return {"type": "path", "max_depth": 2, "hide_emitters": False}


def to_mitsuba(desc, width, height, spp):
    """The Mitsuba scene dict of one description."""
    scene = {"type": "scene", "integrator": _integrator(),
             "sensor": _camera(desc["camera"], width, height, spp)}
    for i, q in enumerate(desc["quads"]):
        scene[f"quad{i}"] = {"type": "rectangle",
                             "to_world": _quad_to_world(q["corner"], q["edge_u"], q["edge_v"]),
                             "bsdf": _twosided(desc["materials"][q["material"]])}
    for i, s in enumerate(desc["spheres"]):
        scene[f"sphere{i}"] = {"type": "sphere", "center": s["center"], "radius": s["radius"],
                               "bsdf": _twosided(desc["materials"][s["material"]])}
    for i, light in enumerate(desc["lights"]):
        if light["type"] == "point":
            scene[f"light{i}"] = {"type": "point", "position": light["position"],
                                  "intensity": {"type": "rgb", "value": light["intensity"]}}
        elif light["type"] == "area":
            scene[f"light{i}"] = {
                "type": "rectangle",
                "to_world": _quad_to_world(light["corner"], light["edge_u"], light["edge_v"]),
                # Mitsuba's area emitter is one-sided (+z), like tilecast's. tilecast's area
                # light is not geometry (camera rays do not see it, it casts no shadow); here it
                # is a black rectangle, out of view and above everything it could shadow.
                "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0, 0, 0]}},
                "emitter": {"type": "area",
                            "radiance": {"type": "rgb", "value": light["radiance"]}}}
    return scene


# ----------------------------------------------------------------------------------------------
# Cornell box: Mitsuba twin of scenes/cornell_box.json.

def _read_mtl(path):
    mats, cur = {}, None
    for line in open(path):
        tok = line.split("#")[0].split()
        if not tok:
            continue
        if tok[0] == "newmtl":
            cur = mats.setdefault(tok[1], {})
        elif cur is not None and tok[0] in ("Kd", "Ka", "Ke", "Ks"):
            cur[tok[0]] = [float(x) for x in tok[1:4]]
    return mats


def _split_obj(path, out_dir):
    """Split an OBJ by `usemtl` into one triangulated OBJ per material (Mitsuba's obj plugin
    ignores materials). Returns {material: file}."""
    verts, faces = [], {}
    cur = None
    for line in open(path):
        tok = line.split("#")[0].split()
        if not tok:
            continue
        if tok[0] == "v":
            verts.append([float(x) for x in tok[1:4]])
        elif tok[0] == "usemtl":
            cur = tok[1]
        elif tok[0] == "f":
            idx = [int(t.split("/")[0]) for t in tok[1:]]
            idx = [i - 1 if i > 0 else len(verts) + i for i in idx]
            for k in range(1, len(idx) - 1):  # fan, as assimp does for a convex quad
                faces.setdefault(cur, []).append((idx[0], idx[k], idx[k + 1]))
    files = {}
    for mat, tris in faces.items():
        fn = os.path.join(out_dir, f"cornell_{mat}.obj")
        used = sorted({i for t in tris for i in t})
        remap = {old: new + 1 for new, old in enumerate(used)}
        with open(fn, "w") as f:
            for i in used:
                f.write("v %.6f %.6f %.6f\n" % tuple(verts[i]))
            for t in tris:
                f.write("f %d %d %d\n" % tuple(remap[i] for i in t))
        files[mat] = fn
    return files


def cornell_mitsuba(scene_json, width, height, spp, work_dir, ambient_as_emission):
    """The shipped Cornell box for Mitsuba.

    * walls/boxes: twosided diffuse with the MTL's Kd (what tilecast imports as `diffuse`);
    * the scene's `area` light: a one-sided rectangle emitter with radiance color*intensity at
      exactly its corner/edges (1.975 m, 5 mm under the ceiling);
    * the OBJ's `light` quad (Kd 0.78, Ke (17,12,4), y = 1.98): tilecast adds its Ke as
      emitted radiance seen by camera rays but it lights nothing (docs: "to light other
      surfaces, add a light"). In Mitsuba it stays a plain diffuse quad; the camera sees the
      rectangle emitter 5 mm in front of it instead, with the same radiance, so the light
      region agrees and nothing is lit twice;
    * tilecast's non-physical `ambient * material.ambient` (0.03 * Ka) has no Mitsuba
      equivalent and is left out unless `ambient_as_emission` (not used by default).
    """
    with open(scene_json) as f:
        sj = json.load(f)
    scene_dir = os.path.dirname(scene_json)
    obj_rel = sj["objects"][0]["file"]
    obj = os.path.join(scene_dir, obj_rel)
    mtl = _read_mtl(os.path.join(os.path.dirname(obj), "CornellBox-Original.mtl"))
    files = _split_obj(obj, work_dir)
    scene = {"type": "scene", "integrator": _integrator(),
             "sensor": _camera(sj["camera"], width, height, spp)}
    for mat, fn in files.items():
        shape = {"type": "obj", "filename": fn, "face_normals": True,
                 "bsdf": _twosided(mtl[mat]["Kd"])}
        if ambient_as_emission:
            amb = [a * b for a, b in zip(sj.get("ambient", [0, 0, 0]), mtl[mat].get("Ka", [0] * 3))]
            if any(amb):
                shape["emitter"] = {"type": "area", "radiance": {"type": "rgb", "value": amb}}
        scene["cb_" + mat] = shape
    for i, light in enumerate(sj["lights"]):
        assert light["type"] == "area"
        radiance = [c * light["intensity"] for c in light["color"]]
        scene[f"light{i}"] = {
            "type": "rectangle",
            "to_world": _quad_to_world(light["corner"], light["edge_u"], light["edge_v"]),
            "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0, 0, 0]}},
            "emitter": {"type": "area", "radiance": {"type": "rgb", "value": radiance}}}
    return scene


# ----------------------------------------------------------------------------------------------
# Rendering and timing.

def read_exr(path):
    bmp = mi.Bitmap(path)
    arr = np.array(bmp, dtype=np.float64)
    return arr[..., :3]


def run_tilecast(binary, scene_path, out_exr, args, extra=()):
    cmd = ["nice", binary, "render", scene_path, "-o", out_exr,
           "--size", f"{args.width}x{args.height}", "--spp", str(args.spp), *extra]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=args.timeout)
    dt = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}")
    return dt, " ".join(cmd)


def run_mitsuba(make_dict, spp, seed=0):
    t0 = time.perf_counter()
    scene = mi.load_dict(make_dict(spp))
    img = mi.render(scene, spp=spp, seed=seed)
    arr = np.array(img, dtype=np.float64)[..., :3]
    return time.perf_counter() - t0, arr


# ----------------------------------------------------------------------------------------------
# Metrics and images.

def srgb8(x, exposure=1.0):
    x = np.clip(x * exposure, 0.0, 1.0)
    s = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)
    return (s * 255.0 + 0.5).astype(np.uint8)


def metrics(test, ref):
    d = test - ref
    mse = float(np.mean(d * d))
    rel = float(np.mean(d * d / (ref * ref + 1e-2)))
    a, b = srgb8(test).astype(float) / 255, srgb8(ref).astype(float) / 255
    mse8 = float(np.mean((a - b) ** 2))
    psnr = 10 * math.log10(1.0 / mse8) if mse8 > 0 else float("inf")
    return {"rmse": math.sqrt(mse), "relmse": rel, "psnr_srgb": psnr}


def mean_ratio(test, ref):
    return [float(test[..., c].mean() / ref[..., c].mean()) if ref[..., c].mean() > 0
            else float("nan") for c in range(3)]


def pixel_ratio_median(test, ref):
    # Median over pixels the reference lights noticeably (avoids dividing by black).
    lum = ref.mean(axis=2)
    mask = lum > 0.05 * lum.max()
    return [float(np.median(test[..., c][mask] / np.maximum(ref[..., c][mask], 1e-6)))
            for c in range(3)]


def diff_map(test, ref):
    """Signed relative difference of luminance, (t - r) / (r + 0.01): red where tilecast is
    brighter, blue where darker, full saturation at +-50 %."""
    lt, lr = test.mean(axis=2), ref.mean(axis=2)
    r = np.clip((lt - lr) / (lr + 0.01) / 0.5, -1, 1)
    out = np.zeros(test.shape[:2] + (3,))
    out[..., 0] = np.where(r > 0, r, 0)
    out[..., 2] = np.where(r < 0, -r, 0)
    out[..., 1] = 0.0
    return (out * 255 + 0.5).astype(np.uint8)


def write_png(path, rgb8):
    mi.Bitmap(np.ascontiguousarray(rgb8), mi.Bitmap.PixelFormat.RGB).write(path)


# ----------------------------------------------------------------------------------------------

def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--tilecast", default=os.path.join(REPO, "build/client/tilecast"))
    ap.add_argument("--out", default=os.path.join(REPO, "bench/results/mitsuba"))
    ap.add_argument("--width", type=int, default=256)
    ap.add_argument("--height", type=int, default=256)
    ap.add_argument("--spp", type=int, default=16, help="tilecast spp and matched Mitsuba spp")
    ap.add_argument("--ref-spp", type=int, default=1024, help="converged Mitsuba reference")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--variant", default=None, help="Mitsuba variant (default scalar_rgb)")
    ap.add_argument("--scenes", default="analytic_point,analytic_area,cornell_box,"
                    "cornell_box_noambient")
    ap.add_argument("--timeout", type=int, default=300)
    args = ap.parse_args()

    # scalar_rgb by default: llvm_ad_rgb with this machine's system LLVM (14/15) died in LLVM
    # instruction selection ("Cannot select ... X86ISD::FMAX") on these scenes.
    variants = [args.variant] if args.variant else ["scalar_rgb"]
    for v in variants:
        try:
            mi.set_variant(v)
            break
        except Exception as e:  # noqa: BLE001
            print(f"variant {v} unavailable: {e}", file=sys.stderr)
    print(f"mitsuba {mi.__version__}, variant {mi.variant()}", flush=True)

    os.makedirs(args.out, exist_ok=True)
    work = tempfile.mkdtemp(prefix="mitsuba-compare-")
    rows = []
    for name in args.scenes.split(","):
        if name == "cornell_box":
            scene_path = os.path.join(REPO, "scenes/cornell_box.json")
            make = lambda spp: cornell_mitsuba(scene_path, args.width, args.height, spp, work,  # noqa: E731
                                               ambient_as_emission=False)
        elif name == "cornell_box_noambient":
            # The shipped box with its non-physical `ambient` (0.03 * Ka) set to 0: the
            # like-for-like comparison. A copy (scene + meshes) in the temp folder.
            cdir = os.path.join(work, "cornell_noambient")
            shutil.copytree(os.path.join(REPO, "scenes/meshes"), os.path.join(cdir, "meshes"),
                            dirs_exist_ok=True)
            with open(os.path.join(REPO, "scenes/cornell_box.json")) as f:
                sj = json.load(f)
            sj.pop("$schema", None)
            sj["ambient"] = [0, 0, 0]
            scene_path = os.path.join(cdir, "cornell_box_noambient.json")
            with open(scene_path, "w") as f:
                json.dump(sj, f, indent=1)
            make = lambda spp: cornell_mitsuba(scene_path, args.width, args.height, spp, work,  # noqa: E731
                                               ambient_as_emission=False)
        else:
            desc = SCENES[name]
            scene_path = os.path.join(work, name + ".json")
            with open(scene_path, "w") as f:
                json.dump(to_tilecast(desc), f, indent=1)
            shutil.copy(scene_path, os.path.join(args.out, name + ".tilecast.json"))
            make = lambda spp, desc=desc: to_mitsuba(desc, args.width, args.height, spp)  # noqa: E731

        exr = os.path.join(work, name + ".tilecast.exr")
        t_times = []
        for _ in range(args.runs):
            dt, cmd = run_tilecast(args.tilecast, scene_path, exr, args)
            t_times.append(dt)
        tc = read_exr(exr)
        print(f"[{name}] tilecast {statistics.median(t_times):.2f}s  ({cmd})", flush=True)

        m_times, m_img = [], None
        for r in range(args.runs):
            dt, m_img = run_mitsuba(make, args.spp, seed=r)
            m_times.append(dt)
        t_ref, ref = run_mitsuba(make, args.ref_spp, seed=12345)
        print(f"[{name}] mitsuba {statistics.median(m_times):.2f}s @ {args.spp} spp, "
              f"reference {t_ref:.1f}s @ {args.ref_spp} spp", flush=True)

        mt = metrics(tc, ref)
        mm = metrics(m_img, ref)
        flip_lr = metrics(tc, ref[:, ::-1])["rmse"]
        flip_ud = metrics(tc, ref[::-1, :])["rmse"]
        ratio = mean_ratio(tc, ref)
        pratio = pixel_ratio_median(tc, ref)
        row = {
            "scene": name, "width": args.width, "height": args.height,
            "tilecast_spp": args.spp, "mitsuba_spp": args.spp, "ref_spp": args.ref_spp,
            "mitsuba_variant": mi.variant(),
            "tilecast_s_median": statistics.median(t_times),
            "tilecast_s_all": " ".join(f"{t:.3f}" for t in t_times),
            "mitsuba_s_median": statistics.median(m_times),
            "mitsuba_s_all": " ".join(f"{t:.3f}" for t in m_times),
            "mitsuba_ref_s": t_ref,
            "tilecast_relmse": mt["relmse"], "tilecast_rmse": mt["rmse"],
            "tilecast_psnr_srgb": mt["psnr_srgb"],
            "mitsuba_lowspp_relmse": mm["relmse"], "mitsuba_lowspp_rmse": mm["rmse"],
            "mitsuba_lowspp_psnr_srgb": mm["psnr_srgb"],
            "ratio_of_means_r": ratio[0], "ratio_of_means_g": ratio[1],
            "ratio_of_means_b": ratio[2],
            "median_pixel_ratio_r": pratio[0], "median_pixel_ratio_g": pratio[1],
            "median_pixel_ratio_b": pratio[2],
            "rmse_vs_ref_flipped_lr": flip_lr, "rmse_vs_ref_flipped_ud": flip_ud,
            "mean_tilecast": " ".join(f"{x:.5f}" for x in tc.reshape(-1, 3).mean(0)),
            "mean_ref": " ".join(f"{x:.5f}" for x in ref.reshape(-1, 3).mean(0)),
        }
        rows.append(row)
        print(json.dumps(row, indent=1), flush=True)

        exposure = 1.0
        side = np.concatenate([srgb8(tc, exposure), srgb8(ref, exposure), diff_map(tc, ref)], axis=1)
        write_png(os.path.join(args.out, f"{name}_side_by_side.png"), side)
        # The linear images stay in the work folder (about 0.5 MB each), out of the repository.
        mi.Bitmap(tc.astype(np.float32)).write(os.path.join(work, f"{name}_tilecast.exr"))
        mi.Bitmap(ref.astype(np.float32)).write(os.path.join(work, f"{name}_mitsuba_ref.exr"))

    with open(os.path.join(args.out, "results.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0].keys()))
        w.writeheader()
        w.writerows(rows)
    print("wrote", os.path.join(args.out, "results.csv"))


if __name__ == "__main__":
    main()
