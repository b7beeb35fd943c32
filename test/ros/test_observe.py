"""``ifoadrc observe``: the offline observer replay over a bag equals the core ESO; errors are
one line. No ROS graph needed."""
from __future__ import annotations

import numpy as np

from ifoadrc_core.bags import BagWriter, SignalRef, observer_replay, open_bag
from bag_messages import T, TS, float64


def test_observe_command_writes_the_core_estimates(tmp_path, capsys):
    n = 400
    path = tmp_path / "obs"
    rng = np.random.default_rng(3)
    u = np.cumsum(rng.normal(0, 0.1, n))
    y = np.cumsum(np.cumsum(u)) * 1e-4
    with BagWriter(path) as bag:
        ys = bag.add_topic("/plant/state", "sensor_msgs/msg/JointState")
        us = bag.add_topic("/controller/u", "sensor_msgs/msg/JointState")
        for k in range(n):
            for cid, name, value, dt in ((ys, "rotor", y[k], 0), (us, "u", u[k], 10)):
                msg = T["sensor_msgs/msg/JointState"](
                    header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](
                        sec=0, nanosec=k * 125_000), frame_id=""),
                    name=[name], position=np.array([value]), velocity=np.zeros(0),
                    effort=np.zeros(0))
                bag.write(cid, 1_000_000 + k * 125_000 + dt,
                          bytes(TS.serialize_cdr(msg, "sensor_msgs/msg/JointState")))
    csv = tmp_path / "estimates.csv"
    from ifoadrc_ros.cli import main as cli

    code = cli(["observe", str(path), "--config", "parameters", "--y-topic", "/plant/state",
                "--y-field", "position", "--y-name", "rotor", "--u-topic", "/controller/u",
                "--u-field", "position", "--u-name", "", "--u-index", "0", "--omega-o-rad-s", "200",
                "--b0", "2.0", "--out", str(csv)])
    out = capsys.readouterr().out
    assert code == 0, out
    assert f"ifo-ESO over {n} samples of /plant/state and /controller/u" in out
    assert f"wrote {n} estimates to {csv}" in out
    table = np.loadtxt(csv, delimiter=",", skiprows=1)
    from ifoadrc_core.observers import ESOConfig

    cfg = ESOConfig(kind="ifo", b0=2.0, ts_s=1.25e-4, omega_o_rad_s=200.0, gamma=0.9)
    with open_bag(path) as bag:
        trace = observer_replay(bag, cfg, SignalRef("/plant/state", "position", "rotor"),
                                SignalRef("/controller/u", "position", index=0))
    assert table.shape == (n, 3 + 4)
    np.testing.assert_array_equal(table[:, 1], y) and np.testing.assert_array_equal(table[:, 2], u)
    # the command runs observer_replay itself: one code path; rtol 1e-15 only for the CSV text round trip
    np.testing.assert_allclose(table[:, 3:], trace.estimates, rtol=1e-15, atol=0)


def test_observe_command_errors_are_one_line(tmp_path, capsys):
    from ifoadrc_ros.cli import main as cli

    bag = tmp_path / "src"
    with BagWriter(bag) as w:
        cid = w.add_topic("/x", "std_msgs/msg/Float64")
        w.write(cid, 1, float64(1.0))
    assert cli(["observe", str(bag)]) == 2  # no parameter snapshot in this bag
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no parameter snapshot of /controller (use --config parameters)" in err[0], err
    assert cli(["observe", str(tmp_path / "missing")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("ifoadrc observe: "), err
