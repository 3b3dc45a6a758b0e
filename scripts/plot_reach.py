#!/usr/bin/python3
"""Slices of each arm's usable workspace with its derived and default safe boxes.

Usage: c3-kin reach > reach.json
       /usr/bin/python3 scripts/plot_reach.py reach.json OUT.png

Reads the JSON of `c3-kin reach` (kin/reach.hpp; docs/kinematics.md "Reach") and draws, for
the left arm (the right arm's is its mirror image in y_B), three slices through the home
TCP of the grid in the arm's base frame: x-y (horizontal, at the home height), x-z and y-z
(vertical). Colour: usable (green); usable at the home orientation but not over the whole
tilt cone (yellow); singular or near a range end (grey); a collision (red: zone, cell box,
other arm, mid plane); no IK on the home branch (white). The derived box is drawn solid, the
default (derived less the inset, rounded) dashed, the configured box dotted.
Needs Debian's python3-matplotlib (hence /usr/bin/python3).
"""
import json
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.colors import ListedColormap  # noqa: E402
from matplotlib.patches import Patch, Rectangle  # noqa: E402
import numpy as np  # noqa: E402

CLASSES = ["usable", "cone only at home", "singular / range end", "collision", "no IK"]
COLOURS = ["#4caf50", "#ffd54f", "#9e9e9e", "#e53935", "#ffffff"]


def classify(r, bits):
    if r == 0:
        return 0
    if r & bits["cone"]:
        return 1
    if r & (bits["zone"] | bits["cell_box"] | bits["other_arm"] | bits["mid_plane"]):
        return 3
    if r & bits["no_ik"]:
        return 4
    return 2


def slice_img(cls, home, axes):
    """2-D array of classes through the home index, axes (a, b) as (columns, rows)."""
    idx = [slice(None) if d in axes else home[d] for d in range(3)]
    s = cls[tuple(idx)]
    return s.T if axes[0] < axes[1] else s


def draw_box(ax, box, axes, style, label):
    lo = [box["lo_m"][d] for d in axes]
    hi = [box["hi_m"][d] for d in axes]
    ax.add_patch(Rectangle((lo[0], lo[1]), hi[0] - lo[0], hi[1] - lo[1], fill=False, lw=1.6,
                           ls=style, ec="k", label=label))


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    with open(sys.argv[1]) as f:
        d = json.load(f)
    bits = d["config"]["bits"]
    arm = d["arms"][0]
    g = arm["grid"]
    n, step, origin = g["n"], g["step_m"], g["origin_m"]
    cls = np.array([classify(r, bits) for r in arm["reason"]]).reshape(n)
    home = [round((arm["home_tcp_m"][i] - origin[i]) / step) for i in range(3)]
    names = ["x_B (m, forward)", "y_B (m, toward the right arm)", "z_B (m, down)"]
    fig, axs = plt.subplots(1, 3, figsize=(16, 5.6))
    cmap = ListedColormap(COLOURS)
    for ax, axes in zip(axs, [(0, 1), (0, 2), (1, 2)]):
        img = slice_img(cls, home, axes)
        ext = [origin[axes[0]] - step / 2, origin[axes[0]] + step * (n[axes[0]] - 0.5),
               origin[axes[1]] - step / 2, origin[axes[1]] + step * (n[axes[1]] - 0.5)]
        ax.imshow(img, origin="lower", extent=ext, cmap=cmap, vmin=-0.5, vmax=4.5,
                  interpolation="nearest")
        draw_box(ax, arm["derived_box"], axes, "-", "derived box")
        draw_box(ax, arm["default_from_derived"], axes, "--", "default (inset, rounded)")
        draw_box(ax, arm["configured_box"], axes, ":", "configured box")
        ax.plot(arm["home_tcp_m"][axes[0]], arm["home_tcp_m"][axes[1]], "k+", ms=12)
        ax.set_xlabel(names[axes[0]])
        ax.set_ylabel(names[axes[1]])
        other = [k for k in range(3) if k not in axes][0]
        ax.set_title(f"{arm['arm']} arm, {names[other].split()[0]} = "
                     f"{arm['home_tcp_m'][other]:.3f} m (home TCP)")
        if axes[1] == 2:
            ax.invert_yaxis()  # z_B points down: the ceiling at the top
    c = d["config"]
    handles = [Patch(fc=COLOURS[i], ec="k", label=CLASSES[i]) for i in range(len(CLASSES))]
    handles += axs[0].get_legend_handles_labels()[0]
    fig.legend(handles=handles, loc="lower center", ncol=8, fontsize=9)
    fig.suptitle(f"Reach at the home orientation and the {c['tilt_max_deg']:.0f} deg cone; "
                 f"grid {1000 * c['step_m']:.0f} mm, boxes checked at half of it "
                 f"(c3-kin reach)")
    fig.tight_layout(rect=(0, 0.1, 1, 0.95))
    fig.savefig(sys.argv[2], dpi=90)


if __name__ == "__main__":
    main()
