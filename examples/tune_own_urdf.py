"""PSO tuning on your own URDF: a two-link arm written here, tuned for FSMC with pyswarms.

Any URDF with revolute/prismatic joints works (``armfuzzy.robot.robots.load("path/to/arm.urdf")``);
the controller defaults and the PSO box are sized from its model and limits.

    python examples/tune_own_urdf.py --out tune-output [--quick]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import armfuzzy as af
from armfuzzy.report.plotting import plot_tuning_history
from armfuzzy.studies.scenarios import get_scenario
from armfuzzy.studies.tuning import tune

LINK = """
  <link name="link{i}">
    <inertial><origin xyz="0.25 0 0"/><mass value="{m}"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="{I}" iyz="0" izz="{I}"/></inertial>
    <visual><origin xyz="0.25 0 0" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.03" length="0.5"/></geometry></visual>
  </link>
  <joint name="joint{i}" type="revolute">
    <parent link="{parent}"/><child link="link{i}"/>
    <origin xyz="{x} 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.8" upper="2.8" effort="{effort}" velocity="3.0"/>
  </joint>"""


def two_link_urdf(path: Path) -> Path:
    """Write a planar two-link arm (0.5 m links, 4 and 2 kg, 60 / 20 N m motors)."""
    body = LINK.format(i=1, m=4.0, I=0.09, parent="base", x=0.0, effort=60.0)
    body += LINK.format(i=2, m=2.0, I=0.045, parent="link1", x=0.5, effort=20.0)
    body += """
  <link name="tool"/>
  <joint name="tool_joint" type="fixed"><parent link="link2"/><child link="tool"/>
    <origin xyz="0.5 0 0"/></joint>"""
    path.write_text(f'<robot name="two_link">\n  <link name="base"/>{body}\n</robot>\n')
    return path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="tune-output", help="output folder")
    parser.add_argument("--quick", action="store_true", help="tiny swarm, short scenario")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    arm = af.robots.load(two_link_urdf(out / "two_link.urdf"))
    scenario = get_scenario("disturbance-1", arm)
    if args.quick:
        scenario = scenario.with_(duration=1.0)
    result = tune(
        "fsmc",
        scenario,
        arm,
        n_particles=4 if args.quick else 10,
        iters=2 if args.quick else 10,
        seed=0,
        warm_start=True,
        progress=not args.quick,
    )
    result.save(out / "fsmc_two_link_gains.json")
    plot_tuning_history({"fsmc": result}, out / "pso_two_link.png", "PSO, FSMC on a two-link arm")
    print(f"best ITAE {result.best_cost:.4g} rad s^2; gains: {out / 'fsmc_two_link_gains.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
