"""The accuracy experiment's quasi-static sweeps for a changed realism parameter, as used to fit xplanar's
assumptions to the paper's Table II (the README's "Realism mode" section lists the values tried).

Run: ``python benchmarks/fit_realism.py '{"finger_play_m": 0.00175}' fingers,y`` (a JSON mapping of ``Realism``
fields over the xplanar preset, then the axes); prints each axis's mean absolute error (mm or deg) in both modes next
to the paper's.
"""

from __future__ import annotations

import json
import sys

from magbot_rl import experiments
from magbot_rl.model.realism import Realism


def main() -> None:
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    overrides, axes = json.loads(sys.argv[1]), sys.argv[2].split(",")
    realism = Realism.from_option({"preset": "xplanar", **overrides})
    for mode_name, single_track in experiments.MODES.items():
        cells = []
        for axis in axes:
            error = experiments._quasi_static(axis, single_track, realism, 9, 2.0)["mean_abs"]
            paper = experiments.PAPER_ACCURACY[mode_name][axis]
            cells.append(f"{axis} {error:.3f} (paper {paper[0] if paper else '-'})")
        print(f"{mode_name}: " + ", ".join(cells), flush=True)


if __name__ == "__main__":
    main()
