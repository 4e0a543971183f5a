"""Draw the distributed layout's q_c map at each patch size of the patch-size sweep.

    python scripts/patch_size_maps.py OUT.png [--seed 2] [--replicate 0]

One panel per ``comms.patch_size`` of scenarios/paper/patch-size.yaml, each the map
that replicate ``--replicate`` of that sweep (root seed ``--seed``) runs on, in
viridis from 0 (denied, dark purple) to 1 (yellow), as the viewer draws it. It also
prints, per patch size and over the first ``--maps`` replicates' maps, how many
separate denied areas there are (4-connected components) and what share of the
denied cells the largest one holds: "many, small" areas against one large one.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from scipy import ndimage

from swarmsim import Simulation
from swarmsim.files import write_atomic
from swarmsim.rng import replicate_seed
from swarmsim.scenario import scenario_from_dict
from swarmsim.sweep import load_sweep, sweep_plan

SWEEP = Path(__file__).resolve().parents[1] / "scenarios" / "paper" / "patch-size.yaml"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("--seed", type=int, default=None, help="root seed (default: the sweep's)")
    parser.add_argument("--replicate", type=int, default=0)
    parser.add_argument("--maps", type=int, default=20, help="replicates whose maps the table averages")
    args = parser.parse_args()

    import io

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    plan = sweep_plan(load_sweep(SWEEP))
    root = plan.root_seed if args.seed is None else args.seed
    sizes = {}
    for cell in plan.cells:  # the map depends on the layout keys and the seed only
        size = cell.scenario["comms"]["patch_size"]
        if size not in sizes:
            sim = Simulation(scenario_from_dict(cell.scenario), seed=replicate_seed(root, args.replicate))
            sizes[size] = sim.maps.quality
    print("| patch_size | denied areas (mean) | largest area / denied cells (mean) |")
    print("|---:|---:|---:|")
    for cell in plan.cells:
        size = cell.scenario["comms"]["patch_size"]
        if size not in sizes or cell.scenario["decision"]["strategy"] != "dc" or \
                cell.scenario["planner"]["movement"] != "rb":
            continue
        counts, shares = [], []
        for i in range(args.maps):
            denied = Simulation(scenario_from_dict(cell.scenario), seed=replicate_seed(root, i)).maps.denied
            labels, n = ndimage.label(denied)
            counts.append(n)
            shares.append(np.bincount(labels.ravel())[1:].max() / denied.sum())
        print(f"| {size} | {np.mean(counts):.1f} | {np.mean(shares):.2f} |")
    fig = Figure(figsize=(2.6 * len(sizes), 3.0), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(sizes), squeeze=False)[0]
    for ax, (size, quality) in zip(axes, sorted(sizes.items()), strict=True):
        image = ax.imshow(quality.T, origin="lower", cmap="viridis", vmin=0, vmax=1)
        denied = (quality == 0).mean()
        ax.set_title(f"patch_size {size} (r_c {denied:.2f})", fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
    fig.colorbar(image, ax=list(axes), shrink=0.8, label="q_c")
    fig.suptitle(f"Distributed layout, r_c = 0.5: replicate {args.replicate} of seed {root}", fontsize=10)
    buf = io.BytesIO()
    fig.savefig(buf, format=args.out.suffix.lstrip(".") or "png", dpi=130)
    write_atomic(args.out, buf.getvalue())
    print(args.out)


if __name__ == "__main__":
    main()
