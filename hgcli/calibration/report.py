"""The calibration report: a JSON-ready dict (saved as report.json) and its text form (printed)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from hgcli.core import payload

from .procedure import PoseMeasurement

Estimate = (payload.PayloadEstimate | payload.JointPayloadEstimate | payload.BiasEstimate
            | payload.JointBiasEstimate)


def _list(v: Any) -> list[float]:
    return [float(x) for x in np.asarray(v).ravel()]


def estimate_dict(est: Estimate, joint_names: Sequence[str] = ()) -> dict[str, Any]:
    """The identified values and their standard deviations, SI units, named with their unit;
    ``joint_names`` name the joint model's residuals (numbered without them)."""
    d: dict[str, Any] = {}
    if isinstance(est, payload.PayloadEstimate | payload.JointPayloadEstimate):
        d.update(mass_kg=float(est.mass), mass_std_kg=float(est.mass_std),
                 com_m=_list(est.com_in_sensor), com_std_m=_list(est.com_std))
    if isinstance(est, payload.PayloadEstimate | payload.BiasEstimate):
        d.update(force_bias_N=_list(est.force_bias), force_bias_std_N=_list(est.force_bias_std),
                 torque_bias_Nm=_list(est.torque_bias),
                 torque_bias_std_Nm=_list(est.torque_bias_std))
    if isinstance(est, payload.JointPayloadEstimate | payload.JointBiasEstimate):
        d.update(joint_offsets_Nm=_list(est.joint_offsets),
                 joint_offsets_std_Nm=_list(est.joint_offsets_std))
        n = len(est.residual_rms)
        axes: Sequence[str] = list(joint_names)[:n] or [f"J{i + 1}" for i in range(n)]
    else:
        axes = payload.WRENCH_AXES
    d["residual_rms"] = {a: float(v) for a, v in zip(axes, est.residual_rms, strict=True)}
    d["residual_sigma"] = {a: float(v) for a, v in zip(axes, est.residual_sigma, strict=True)}
    if not isinstance(est, payload.BiasEstimate | payload.JointBiasEstimate):
        d["condition_number"] = float(est.condition_number)
        d["rank"] = int(est.rank)
    d["poses"] = int(est.n_poses)
    return d


def pose_dicts(measurements: Sequence[PoseMeasurement]) -> list[dict[str, Any]]:
    """What was measured at every pose."""
    return [{
        "label": m.label,
        "q_deg": _list(np.degrees(m.q)),
        "gravity_in_sensor": _list(m.gravity_in_sensor),
        "wrench_mean": _list(m.wrench_mean), "wrench_std": _list(m.wrench_std),
        "wrench_samples": m.wrench_samples,
        "tau_external_mean": _list(m.tau_mean), "tau_external_std": _list(m.tau_std),
        "ticks": m.ticks, "max_joint_speed": float(m.max_joint_speed),
    } for m in measurements]


def _vec(values: Sequence[float], scale: float, digits: int, sign: str = "+") -> str:
    return "[" + ", ".join(f"{v * scale:{sign}.{digits}f}" for v in values) + "]"


def _std(values: Sequence[float], scale: float, digits: int) -> str:
    return _vec(values, scale, digits, sign="")


def format_report(report: dict[str, Any]) -> str:
    """The report as the lines `hg calibrate` prints."""
    e = report["estimate"]
    kind = report["model"]
    titles = {"wrench": "wrench-space model, 10 parameters",
              "joint": "joint-space model, mass + centre of mass + 7 joint offsets",
              "bias": "bias only, mass and centre of mass known",
              "joint-bias": "joint offsets only, mass and centre of mass known"}
    lines = [f"calibrated tool {report['tool_name']!r} from {e['poses']} poses, wrench source "
             f"{report['wrench']} ({titles[kind]})"]
    if "mass_kg" in e:
        lines.append(f"  mass            {e['mass_kg']:.5f} kg  ± {e['mass_std_kg'] * 1e3:.2g} g")
        lines.append(f"  centre of mass  {_vec(e['com_m'], 1e3, 3)} mm  ± "
                     f"{_std(e['com_std_m'], 1e3, 3)} mm  (sensor frame)")
    if "force_bias_N" in e:
        lines.append(f"  force bias f0   {_vec(e['force_bias_N'], 1, 4)} N  ± "
                     f"{_std(e['force_bias_std_N'], 1, 4)} N")
        lines.append(f"  torque bias t0  {_vec(e['torque_bias_Nm'], 1e3, 2)} mN·m  ± "
                     f"{_std(e['torque_bias_std_Nm'], 1e3, 2)} mN·m")
    if "joint_offsets_Nm" in e:
        lines.append(f"  joint offsets   {_vec(e['joint_offsets_Nm'], 1, 3)} N·m  ± "
                     f"{_std(e['joint_offsets_std_Nm'], 1, 3)} N·m")
    rms, sig = e["residual_rms"], e["residual_sigma"]
    worst = max(sig.values())
    if kind in ("joint", "joint-bias"):
        res = "  ".join(f"{a} {v * 1e3:.2f}" for a, v in rms.items()) + " mN·m"
    else:
        res = ("  ".join(f"{a} {rms[a] * 1e3:.2f}" for a in payload.WRENCH_AXES[:3]) + " mN;  "
               + "  ".join(f"{a} {rms[a] * 1e3:.3f}" for a in payload.WRENCH_AXES[3:]) + " mN·m")
    lines.append(f"  residual RMS    {res}  (at most {worst:.1f} sigma of the averaged noise)")
    if "condition_number" in e:
        lines.append(f"  condition       {e['condition_number']:.3g} (column-scaled; refused "
                     f"above {report['limits']['max_condition']:g})")
    cov = report.get("coverage")
    if cov:
        missing = ", ".join(cov["missing"]) or "none"
        lines.append(f"  gravity         {cov['distinct']} distinct directions in the sensor "
                     f"frame; half-axes with none within 60 deg: {missing}")
    if report.get("tool_file"):
        lines.append(f"tool file: {report['tool_file']}")
    if report.get("report_file"):
        lines.append(f"report: {report['report_file']}")
    return "\n".join(lines)
