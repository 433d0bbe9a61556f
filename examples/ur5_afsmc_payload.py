"""AFSMC on a UR5 (example-robot-data) under Disturbance I with a 2 kg payload at the tool.

The controller's defaults are sized from the UR5's own model and limits (the ``robot`` preset);
the plant saturates at the UR5's effort limits (150 / 28 N m); the payload is a point mass at
``tool0`` that only the plant carries. Writes an HTML animation (AFSMC beside FSMC and SMC) and
prints the indices and the limit report.

    python examples/ur5_afsmc_payload.py --out ur5-output [--quick]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import armfuzzy as af
from armfuzzy.report.animation import export_html
from armfuzzy.sim.metrics import compute_indices
from armfuzzy.studies.scenarios import get_scenario


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="ur5-output", help="output folder")
    parser.add_argument("--quick", action="store_true", help="2 s instead of the full scenario")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    ur5 = af.robots.load("ur5")
    scenario = get_scenario("disturbance-1", ur5).with_(
        payload=af.Payload(ur5.tool_frame, 2.0), name="disturbance-1 + 2 kg tool payload"
    )
    if args.quick:
        scenario = scenario.with_(duration=2.0)
    runs = af.compare(scenario, ("smc", "fsmc", "afsmc"), ur5)
    for name, res in runs.items():
        idx = compute_indices(res)
        print(
            f"{name:6s} ITAE {idx['itae']:.4g} rad s^2, RMS error {idx['rmse']:.4g} rad, "
            f"peak |tau| {np.round(idx['peak_tau'], 1).tolist()} N m "
            f"(limits {np.round(idx['effort_limit'], 0).tolist()}), "
            f"saturated {np.round(idx['saturation_fraction'], 3).tolist()}"
        )
    page = export_html(runs, out / "ur5_afsmc_payload.html", ur5)
    print(f"animation: {page} ({page.stat().st_size / 1e6:.1f} MB)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
