#!/usr/bin/env python3
"""The pictures of docs/design.md, "Light and shadows", and how far the
shadows moved when the light grid changed.

For each data set (rf-gen head and spheres, 128^3 by default) it renders
four 256x256 images with rf-render and puts them side by side, 4 pixels of
white between them, in docs/figures/light-NAME.png:
headlight shading; --light=-60,45; --light=-60,45 --shadows; --shadows
unshaded.

With --compare=OTHER_BUILD it also renders the shadowed image with the
rf-render of OTHER_BUILD and prints, per data set, how many pixels differ
and the largest and mean absolute difference per channel (8-bit), and the
PSNR: a check of what a change of the light grid's definition does to the
picture.

With --levels it writes instead docs/figures/light-levels-NAME.png: the
shadowed image with the light from levels 0, 1 and 2 (--shadow-level, R 4,
so 4, 2 and 1 voxels of the level apart), and prints each one's
difference from level 0's.

  python3 bench/light_figures.py --build=BUILD [--size=128]
      [--out=docs/figures] [--work=/tmp/rf-light-figures] [--compare=BUILD2] [--levels]

Needs matplotlib (python3-matplotlib) for reading and writing PNG.
"""
import argparse
import math
import os
import subprocess

import matplotlib.image as mpimg
import numpy as np

VARIANTS = [
    ("headlight", ["--shading"]),
    ("light", ["--shading", "--light=-60,45"]),
    ("shadows", ["--shading", "--light=-60,45", "--shadows"]),
    ("shadows-unshaded", ["--light=-60,45", "--shadows"]),
]


def render(build, vol, data, opts, out):
    cmd = [os.path.join(build, "tools", "rf-render"), "--volume=" + vol, "--tf=" + data,
           "--size=256", "--quiet", "--output=" + out] + opts
    subprocess.run(cmd, check=True)
    return mpimg.imread(out)[:, :, :3]


def difference(a, b):
    """Pixels that differ, largest and mean 8-bit difference, PSNR."""
    d = np.abs(np.round(a * 255).astype(int) - np.round(b * 255).astype(int))
    mse = float(np.mean(d.astype(float) ** 2))
    psnr = 10 * math.log10(255.0 ** 2 / mse) if mse else float("inf")
    return int(np.count_nonzero(d.max(axis=2))), int(d.max()), float(d.mean()), psnr


def side_by_side(panels, out):
    gap = np.ones((panels[0].shape[0], 4, 3), dtype=panels[0].dtype)
    row = [panels[0]]
    for p in panels[1:]:
        row += [gap, p]
    mpimg.imsave(out, np.concatenate(row, axis=1))
    print("wrote", out)


def levels(args, vol, data):
    opts = VARIANTS[2][1] + ["--shadow-res=4"]
    panels = [render(args.build, vol, data, opts + ["--shadow-level=%d" % L],
                     os.path.join(args.work, "%s-level%d.png" % (data, L))) for L in range(3)]
    side_by_side(panels, os.path.join(args.out, "light-levels-%s.png" % data))
    for L in (1, 2):
        n, mx, mean, psnr = difference(panels[L], panels[0])
        print("%s %d^3, light from level %d against level 0: %d of %d pixels differ, max %d, "
              "mean %.3f, PSNR %.1f dB" % (data, args.size, L, n, 256 * 256, mx, mean, psnr))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--build", default="build")
    ap.add_argument("--size", type=int, default=128, help="volume edge (128)")
    ap.add_argument("--out", default="docs/figures")
    ap.add_argument("--work", default="/tmp/rf-light-figures")
    ap.add_argument("--compare", help="another build: compare its shadowed images")
    ap.add_argument("--levels", action="store_true", help="the light from levels 0, 1, 2")
    args = ap.parse_args()
    os.makedirs(args.work, exist_ok=True)
    gen = os.path.join(args.build, "tools", "rf-gen")
    for data in ("head", "spheres"):
        vol = os.path.join(args.work, "%s-%d.nrrd" % (data, args.size))
        if not os.path.exists(vol):
            subprocess.run([gen, data, "--size=%d" % args.size, "-o", vol], check=True)
        if args.levels:
            levels(args, vol, data)
            continue
        panels = [render(args.build, vol, data, opts, os.path.join(args.work, "%s-%s.png" % (data, n)))
                  for n, opts in VARIANTS]
        side_by_side(panels, os.path.join(args.out, "light-%s.png" % data))
        if args.compare:
            theirs = render(args.compare, vol, data, VARIANTS[2][1],
                            os.path.join(args.work, "%s-other.png" % data))
            n, mx, mean, psnr = difference(panels[2], theirs)
            print("%s shadowed against %s: %d of %d pixels differ, max %d, mean %.3f, PSNR %.1f dB"
                  % (data, args.compare, n, 256 * 256, mx, mean, psnr))


if __name__ == "__main__":
    main()
