#!/usr/bin/env python3
"""What the Grasp arm's wood map refused, against the simulator's truth.

Every "touches the tree (wood map, N voxels) at (x, y, z)" refusal in an arm log is a wood-map
voxel in the way of a pose. This script finds, for each such contact, the nearest true wood
surface and the nearest apple surface of the tree the run used, and says which it was:

    coharvest_sim --scene sim/scenes/orchard_row.yaml --seed 11 --dump-tree /tmp/tree11.json
    python3 sim/tools/wood_refusals.py --tree /tmp/tree11.json RUN/logs/grasp_arm.log [--near 0.03]

"wood": within --near of a branch or the trunk; "apple": within --near of an apple (a voxel of
an apple the detector missed); "nothing": free space in the truth (a phantom voxel).
"""
import argparse
import json
import math
import re
import sys

CONTACT = re.compile(r"(\w+) touches the tree \(wood map, \d+ voxels\) at \((-?[\d.]+), (-?[\d.]+), (-?[\d.]+)\)")


def segment_distance(p, a, b):
    ab = [b[i] - a[i] for i in range(3)]
    ap = [p[i] - a[i] for i in range(3)]
    den = sum(x * x for x in ab)
    t = 0.0 if den == 0 else max(0.0, min(1.0, sum(ap[i] * ab[i] for i in range(3)) / den))
    return math.dist(p, [a[i] + t * ab[i] for i in range(3)])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tree", required=True, help="JSON written by coharvest_sim --dump-tree for the run's scene and seed")
    ap.add_argument("--near", type=float, default=0.03, help="a contact this close (m) to a surface is that surface")
    ap.add_argument("log", help="the Grasp arm's log (RUN/logs/grasp_arm.log)")
    args = ap.parse_args()
    try:
        with open(args.tree) as f:
            tree = json.load(f)
        wood, apples = tree["wood"], tree["apples"]
    except (OSError, ValueError, KeyError) as e:
        print(f"wood_refusals: cannot read the tree '{args.tree}': {e}", file=sys.stderr)
        return 2
    counts = {"wood": 0, "apple": 0, "nothing": 0}
    seen = set()
    with open(args.log, errors="replace") as f:
        for line in f:
            for link, *xyz in CONTACT.findall(line):
                p = tuple(float(v) for v in xyz)
                if p in seen:
                    continue
                seen.add(p)
                to_wood = min(segment_distance(p, w["a"], w["b"]) - w["radius"] for w in wood)
                to_apple = min(math.dist(p, a["centre"]) - a["radius"] for a in apples)
                kind = "wood" if to_wood <= args.near else "apple" if to_apple <= args.near else "nothing"
                counts[kind] += 1
                print(f"{link:14s} at ({p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}): wood {to_wood:+.3f} m, apple {to_apple:+.3f} m -> {kind}")
    total = sum(counts.values())
    print(f"{total} distinct contacts: " + ", ".join(f"{k} {v}" for k, v in counts.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
