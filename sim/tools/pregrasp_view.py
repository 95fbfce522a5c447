#!/usr/bin/env python3
"""What the Grasp arm's wrist camera sees of an apple from the approach's pre-grasp pose.

The approach looks again from the pre-grasp pose (the cup `--standoff` from the apple's centre on
the line from `--from`, the tool axis through the centre). The D435 sits 8.5 cm off the tool axis
beside the gripper's tube (models/ur5/ur5.urdf), so from there the apple lies in the image's
right part, where the tube is: this script renders that view with the simulator, then localizes
it twice with the shipped detector, once with the rendered depth and once with the depth zeroed
(what hil camera_faults' depth holes leave: the pinhole model from the box alone):

    python3 sim/tools/pregrasp_view.py --bin build/ci/bin --scene sim/scenes/paper_two_apples.yaml \\
        --apple -0.22 -0.15 1.40 --from -0.428 -0.177 1.45 --out /tmp/pregrasp

It prints the boxes and both placements and leaves DIR/color.png (look at it) and the frame
folders for `coharvest localize`. Python standard library only.
"""
import argparse
import json
import math
import os
import re
import struct
import subprocess
import sys
import zlib


def unit(v):
    n = math.sqrt(sum(x * x for x in v))
    return [x / n for x in v]


def cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def zero_depth_png(path, width, height):
    """A 16-bit greyscale PNG of zeros (no depth anywhere)."""
    row = b"\x00" + b"\x00\x00" * width
    raw = zlib.compress(row * height)

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n")
        f.write(chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 16, 0, 0, 0, 0)))
        f.write(chunk(b"IDAT", raw))
        f.write(chunk(b"IEND", b""))


def scene_value(text, key):
    m = re.search(r"grasp:\s*\n(?:\s+.*\n)*?\s+" + key + r":\s*\[([^\]]*)\]", text)
    if not m:
        sys.exit(f"{key} of arms.grasp not found in the scene")
    return [float(x) for x in m.group(1).split(",")]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bin", required=True, help="folder with coharvest and coharvest_sim")
    ap.add_argument("--scene", required=True)
    ap.add_argument("--apple", type=float, nargs=3, required=True, help="apple centre, world, m")
    ap.add_argument("--from", dest="origin", type=float, nargs=3, required=True,
                    help="where the approach looks from (its node), world, m")
    ap.add_argument("--standoff", type=float, default=0.12, help="cup to apple centre, m (radius + grasp.standoff_m)")
    ap.add_argument("--roll-deg", type=float, default=0.0, help="turn about the tool axis")
    ap.add_argument("--out", required=True)
    args = ap.parse_args()

    text = open(args.scene, encoding="utf-8").read()
    base = scene_value(text, "base_xyz")
    q0 = scene_value(text, "initial_q_deg")
    z = unit([args.apple[i] - args.origin[i] for i in range(3)])
    down = [0.0, 0.0, -1.0]
    x = unit([down[i] - z[i] * sum(down[j] * z[j] for j in range(3)) for i in range(3)])
    y = cross(z, x)
    c, s = math.cos(math.radians(args.roll_deg)), math.sin(math.radians(args.roll_deg))
    x, y = [c * x[i] + s * y[i] for i in range(3)], [-s * x[i] + c * y[i] for i in range(3)]
    rotation = [x[0], y[0], z[0], x[1], y[1], z[1], x[2], y[2], z[2]]  # columns x y z, row-major
    tcp = [args.apple[i] - z[i] * args.standoff - base[i] for i in range(3)]  # the scene's bases are unrotated
    ik = subprocess.run([os.path.join(args.bin, "coharvest"), "ik", "--frame", "tcp", "--json",
                         "--position", " ".join(map(str, tcp)), "--rotation", " ".join(map(str, rotation)),
                         "--near", " ".join(str(math.radians(v)) for v in q0)], capture_output=True, text=True)
    if ik.returncode != 0:
        sys.exit("coharvest ik: " + ik.stdout + ik.stderr)
    q = json.loads(ik.stdout)["solutions"][0]["q"]

    os.makedirs(args.out, exist_ok=True)
    old = "initial_q_deg: [" + re.search(r"grasp:\s*\n(?:\s+.*\n)*?\s+initial_q_deg:\s*\[([^\]]*)\]", text).group(1) + "]"
    scene = os.path.join(args.out, "scene.yaml")
    with open(scene, "w", encoding="utf-8") as f:
        f.write(text.replace(old, "initial_q_deg: [" + ", ".join(f"{math.degrees(v):.4f}" for v in q) + "]", 1))
    snap = os.path.join(args.out, "snapshot")
    r = subprocess.run([os.path.join(args.bin, "coharvest_sim"), "--scene", scene, "--snapshot", snap],
                       capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit("coharvest_sim: " + r.stdout + r.stderr)

    camera = {"width": 640, "height": 480, "fx": 615.0, "fy": 615.0, "cx": 320.0, "cy": 240.0, "joint_positions": q,
              "world_T_base": [[1, 0, 0, base[0]], [0, 1, 0, base[1]], [0, 0, 1, base[2]], [0, 0, 0, 1]]}
    for name in ("depth", "no_depth"):
        d = os.path.join(args.out, name)
        os.makedirs(d, exist_ok=True)
        with open(os.path.join(snap, "grasp_color.png"), "rb") as src, open(os.path.join(d, "color.png"), "wb") as dst:
            dst.write(src.read())
        if name == "depth":
            with open(os.path.join(snap, "grasp_depth.png"), "rb") as src, open(os.path.join(d, "depth.png"), "wb") as dst:
                dst.write(src.read())
        else:
            zero_depth_png(os.path.join(d, "depth.png"), 640, 480)
        with open(os.path.join(d, "camera.json"), "w", encoding="utf-8") as f:
            json.dump(camera, f)
    with open(os.path.join(snap, "grasp_color.png"), "rb") as src, open(os.path.join(args.out, "color.png"), "wb") as dst:
        dst.write(src.read())

    print(f"pre-grasp TCP {[round(v + base[i], 3) for i, v in enumerate(tcp)]} (world), joints {[round(v, 3) for v in q]}")
    boxes = subprocess.run([os.path.join(args.bin, "coharvest"), "detect", os.path.join(args.out, "color.png")],
                           capture_output=True, text=True)
    print(boxes.stdout.strip())
    for name in ("depth", "no_depth"):
        out = subprocess.run([os.path.join(args.bin, "coharvest"), "localize", "--frame", os.path.join(args.out, name)],
                             capture_output=True, text=True)
        print(f"-- {name}:")
        for line in out.stdout.splitlines():
            m = re.search(r"world \[(-?[\d.]+), (-?[\d.]+), (-?[\d.]+)\]", line)
            off = f"  ({100 * math.dist([float(g) for g in m.groups()], args.apple):.1f} cm from the apple)" if m else ""
            print(line + off)
    return 0


if __name__ == "__main__":
    sys.exit(main())
