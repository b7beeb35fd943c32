"""The Section V LTI plant behind the same nodes (plant=lti), lockstep over DDS, against the
sample loop ``y = plant.output; u = ctrl.step(r, y); plant.step(u, d)`` in one process."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ros_helpers import Collector, stack_cmd, unique_by_stamp

pytest.importorskip("rclpy")

ROOT = Path(__file__).resolve().parents[2]
TS = 1.0 / 8000.0


def _section5_values(**changes):
    import yaml

    from ifoadrc_ros.controller_params import CONTROLLER_SPECS

    v = {s.name: s.default for s in CONTROLLER_SPECS}
    doc = yaml.safe_load((ROOT / "config" / "servo_section5.yaml").read_text())["/**/controller"]["ros__parameters"]

    def flat(prefix, d):
        for k, x in d.items():
            if isinstance(x, dict):
                yield from flat(f"{prefix}{k}.", x)
            else:
                yield f"{prefix}{k}", x

    v.update({k: (float(x) if isinstance(v.get(k), float) else x) for k, x in flat("", doc)})
    v.update(changes)
    return v


def test_section5_plant_lockstep_equals_sample_loop(ros_procs):
    from ifoadrc_core.controllers import ADRCController
    from ifoadrc_core.presets import section5_plant

    from ifoadrc_ros.controller_params import lti_adrc_config

    col = Collector(("measurement", "command"))
    try:
        dur, d = 0.1, 2.0
        child = ros_procs.start("stack", stack_cmd(
            "--params-file", str(ROOT / "config" / "servo_section5.yaml"), "--duration", str(dur),
            "--plant-param", "min_subscribers:=2", "--plant-param", "hold_at_s:=0.0",
            "--plant-param", f"lti.disturbance:={d}", "--controller-param", "reference.times_s:=[0.01]"))
        col.release_plant()
        assert col.spin_until(lambda: child.popen.poll() is not None, 25.0), "stack did not finish"
        col.spin_until(lambda: False, 0.3)
        assert child.popen.returncode == 0
        rows = unique_by_stamp(col.decoded("measurement"))
        n = round(dur / TS)
        assert [s for s, _ in rows] == [k * 125000 for k in range(n)]
        plant = section5_plant(ts_s=TS)
        ctrl = ADRCController(lti_adrc_config(_section5_values()))
        ys, us = [], []
        for k in range(n):
            y = plant.output
            u = ctrl.step(1.0 if k * TS >= 0.01 else 0.0, y)
            ys.append(y)
            us.append(u)
            plant.step(u, d)
        # the nodes run these same Python objects (float64 on the wire, exact); the tolerance is
        # not needed for rounding on one machine and a lost or doubled sample is an O(1) change
        np.testing.assert_allclose([v["y"] for _, v in rows], ys, rtol=1e-9, atol=1e-12)
        cmds = unique_by_stamp(col.decoded("command"))
        np.testing.assert_allclose([v["u"] for _, v in cmds], us, rtol=1e-9, atol=1e-12)
        assert max(ys) > 0.5  # the unit step is tracked
    finally:
        col.close()
