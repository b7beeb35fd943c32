"""Parameter validation never blocks the loop (issue 14 item 2): the stability check of every
admissible parameter set builds a realization of at most ``CHECK_STATES_MAX`` states (the cost of
its eigenvalues is bounded by construction). Timings: ``bench/bench_param_sets.py``."""
from __future__ import annotations

import pytest

from ifoadrc_ros.controller_params import (CHECK_STATES_MAX, CONTROLLER_SPECS, GL_MEMORY_MAX, controller_config, nominal_plant,
                                           stability_realization)
from ifoadrc_ros.parameters import by_name, check_value

#: the costliest admissible observers: every extreme value of every parameter is tried on each
BASES = ({"algorithm": "ifo", "fo_method": "gl"}, {"algorithm": "fo", "fo_method": "gl"},
         {"algorithm": "ifo", "fo_method": "oustaloup", "fo_order": 12},
         {"algorithm": "ifo", "fo_method": "irid", "fo_order": 12, "fo_irid_window": 100000})


def _values(**kw):
    return {s.name: s.default for s in CONTROLLER_SPECS} | kw


def test_the_gl_memory_reaches_the_check_and_is_capped():
    sizes = {m: stability_realization(v, controller_config(v)).shape[0]
             for m in (10, GL_MEMORY_MAX) for v in [_values(algorithm="ifo", fo_method="gl", fo_gl_memory=m)]}
    assert sizes[GL_MEMORY_MAX] - sizes[10] == 5 * (GL_MEMORY_MAX - 10)  # five GL shift registers of M - 1 states
    assert CHECK_STATES_MAX / 2 < sizes[GL_MEMORY_MAX] <= CHECK_STATES_MAX  # the bound is tight, not decorative
    spec = by_name(CONTROLLER_SPECS)["fo_gl_memory"]
    assert check_value(spec, GL_MEMORY_MAX + 1).startswith(f"fo_gl_memory={GL_MEMORY_MAX + 1} is out of range")


@pytest.mark.parametrize("base", BASES, ids=lambda b: "-".join(map(str, b.values())))
def test_every_extreme_value_keeps_the_check_within_its_size(base):
    checked: set = set()
    for spec in CONTROLLER_SPECS:
        for value in spec.extremes():
            v = _values(**base) | {spec.name: value}
            try:
                cfg = controller_config(v)
                key = nominal_plant(v, cfg)[:3]  # what the check depends on
                if key in checked:
                    continue
                n = stability_realization(v, cfg).shape[0]
            except ValueError:  # refused by the configuration's (or the realization's) own rules
                continue
            assert n <= CHECK_STATES_MAX, (spec.name, value, n)
            checked.add(key)
    assert len(checked) > 20


def test_costly_sets_during_a_lockstep_run_cause_no_timeout(ros_procs):
    """The issue's stall: live sets of the costliest observer (``fo_method gl`` at its largest
    memory, both FO and IFO, the extreme gains) while a lockstep stack runs: every set is answered
    and the plant reports zero lockstep timeouts (2 s each; before the cap one ``gl`` set took
    75-107 s)."""
    import re
    import subprocess

    pytest.importorskip("rclpy")
    from ros_helpers import stack_cmd

    from ifoadrc_ros.param import ParamClient

    child = ros_procs.start("stack", stack_cmd("--duration", "1.5", "--no-record"), stderr=subprocess.PIPE)
    sets = [{"fo_method": "gl"}, {"algorithm": "fo"}, {"gain_scale": 1.4}, {"algorithm": "ifo"},
            {"omega_o": 1.0}, {"omega_o": 700.0}, {"gamma": 0.99}, {"fo_gl_memory": 10}, {"fo_method": "preset"}]
    answered = []
    with ParamClient(timeout_s=20.0) as pc:
        for values in sets:
            if child.popen.poll() is not None:
                break
            answered.append(pc.set("/controller", values)[0])
    _, err = child.popen.communicate(timeout=60)
    assert child.popen.returncode == 0, err
    assert len(answered) >= 4 and all(answered), (answered, err)
    m = re.search(r"finished: \d+ steps.*timeouts (\d+)", err)
    assert m and m.group(1) == "0", err
