"""Calibration logging: the pose set, the samples and the fit residuals, read back from the .rrd."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from viz_rrd import column, entities, static_value

from hgcli.kinematics import Kinematics
from hgcli.viz import scene
from hgcli.viz.calibration import open_calibration
from hgcli.viz.options import RerunMode, RerunOptions


def test_pose_set_samples_and_residuals(tmp_path: Path, tool) -> None:
    q_poses = np.deg2rad([[0, 30, 0, -90, 0, 60, 0], [40, 20, 0, -80, 30, 50, 10],
                          [-40, 45, 10, -70, -30, 40, -20]])
    viz = open_calibration(RerunOptions(RerunMode.SAVE), tmp_path, tool, "calibrate")
    assert open_calibration(RerunOptions(RerunMode.OFF), tmp_path, tool) is None
    viz.pose_set(q_poses)
    for t, q in enumerate(q_poses):
        viz.robot(float(t), q)
    wrench = np.array([[0.1, 0.2, -11.7, 0.01, -0.02, 0.0]] * 3) + np.arange(3)[:, None]
    for i, (q, w) in enumerate(zip(q_poses, wrench, strict=True)):
        viz.sample(i, q, w)
    res_f = np.array([[0.01, -0.02, 0.005], [0.0, 0.01, -0.01], [0.02, 0.0, 0.0]])
    res_t = res_f * 0.1
    viz.residuals(res_f, res_t)
    viz.report("# fit\nmass 1.2 kg")
    viz.close()
    rrd = tmp_path / "rerun.rrd"
    found = entities(rrd)
    for e in (scene.CALIBRATION_POSES, scene.RESIDUALS_FORCE, scene.RESIDUALS_TORQUE,
              scene.CALIBRATION_REPORT, scene.body_path("link4"), scene.TCP):
        assert e in found
    kin = Kinematics(T_flange_tcp=tool.tcp.matrix(), T_flange_sensor=tool.sensor.matrix())
    tcp = np.array(static_value(rrd, scene.CALIBRATION_POSES, "Points3D:positions"))
    np.testing.assert_allclose(tcp, [kin.compute(q).p_base_tcp for q in q_poses], atol=1e-6)
    poses, rows = column(rrd, scene.RESIDUALS_FORCE, "Scalars:scalars", timeline="pose")
    assert list(poses) == [0, 1, 2]
    np.testing.assert_array_equal(np.array(rows), res_f)
    _, rows = column(rrd, scene.RESIDUALS_TORQUE, "Scalars:scalars", timeline="pose")
    np.testing.assert_array_equal(np.array(rows), res_t)
    _, rows = column(rrd, scene.WRENCH_MEASURED, "Scalars:scalars", timeline="pose")
    np.testing.assert_array_equal(np.array(rows), wrench)
    poses, _ = column(rrd, scene.body_path("link7"), "Transform3D:translation", timeline="pose")
    assert list(poses) == [0, 1, 2]
