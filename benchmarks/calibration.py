"""Calibration accuracy against sensor noise and number of poses (flange sensor, simulation).

The physical tool is tests/data/tool_medium.toml (1.6 kg, sensor turned -90 deg); the user
believes 1 kg on the axis. For each sensor noise level (per sample at 1 kHz) and each pose count
(the first N of the default set), `hg calibrate` runs once; the table gives the errors of the
identified mass, centre of mass and force bias.

Run: ``.venv/bin/python benchmarks/calibration.py``.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
import tomli_w
from common import ROOT

from hgcli import session
from hgcli.calibration import poses
from hgcli.calibration import run as calibration_run
from hgcli.errors import HgError

DATA = ROOT / "tests" / "data"
F0, T0 = [1.5, -0.8, 2.0], [0.05, -0.03, 0.02]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--noise", type=float, nargs="+", default=[0.02, 0.05, 0.2])
    ap.add_argument("--poses", type=int, nargs="+", default=[6, 9, 12])
    args = ap.parse_args(argv)
    true = session.load_tool(str(DATA / "tool_medium.toml"))
    believed = true.model_copy(update={"mass": 1.0, "com": [0.0, 0.0, 0.05]})
    entries = poses.default_pose_file().pose
    print(
        "| force noise [N] (torque noise [N·m]) | poses | mass error [g] | CoM error [mm] | "
        "force bias error [N] | condition number |"
    )
    print("|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for k, sigma in enumerate(args.noise):
            for n in args.poses:
                pose_file = Path(tmp) / f"poses-{n}.toml"
                pose_file.write_text(
                    tomli_w.dumps({"pose": [e.model_dump(exclude_none=True) for e in entries[:n]]})
                )
                req = calibration_run.CalibrateRequest(
                    robot="sim",
                    wrench="ft",
                    tool=believed,
                    out=Path(tmp) / f"run-{k}-{n}",
                    pose_file=pose_file,
                    seed=10 * k + n,
                    robot_options={"tool": str(DATA / "tool_medium.toml")},
                    wrench_options={
                        "force_noise": sigma,
                        "torque_noise": sigma / 25.0,
                        "force_bias": F0,
                        "torque_bias": T0,
                    },
                )
                label = f"| {sigma:g} ({sigma / 25:.4f}) | {n} |"
                try:
                    out = calibration_run.run_calibrate(req)
                except HgError as err:
                    print(f"{label} refused: {str(err)[:80]} | | | |")
                    continue
                dm = abs(out.tool.mass - true.mass) * 1e3
                dc = float(np.linalg.norm(np.subtract(out.tool.com, true.com))) * 1e3
                df = float(np.abs(np.subtract(out.tool.force_bias, F0)).max())
                cond = out.report["estimate"].get("condition_number", float("nan"))
                print(f"{label} {dm:.3f} | {dc:.4f} | {df:.4f} | {cond:.1f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
