"""Group 2 of ``ftsmc bench``: the generated controller step per call, double and float."""
from __future__ import annotations

from .. import simulate
from ..build import function_entry, generated_dir
from .harness import Modes, TimedC, interleaved, say

CTRL_MODEL = "arm2pm"


def bench_steps(modes: Modes, scen) -> dict:
    """step_ns: controller id -> {double, float} ns per call."""
    samplers = {}
    for cid in simulate.CONTROLLER_IDS:
        prob = simulate.problem(scen, cid, 1)
        x0 = simulate.initial_state(prob)
        qd, dqd, ddqd = simulate.sines_eval(*prob.ref, prob.nq, 0.0)
        inputs = [prob.q0, prob.dq0, qd, dqd, ddqd, x0, prob.p_ctrl, prob.tau_max]
        entry = function_entry(f"{CTRL_MODEL}_{cid}_step")
        sizes = [o["shape"][0] * o["shape"][1] for o in entry["outputs"]]
        for precision in ("double", "float"):
            files = entry["files"][precision]
            timed = TimedC(generated_dir() / files["c"], files["symbol"], sizes, precision)
            samplers[(cid, precision)] = timed.sampler(inputs, modes.sample_s)
    say(f"timing {len(samplers)} controller steps ...")
    out = {}
    for (cid, precision), fig in interleaved(samplers, modes.repeats).items():
        out.setdefault(cid, {})[precision] = fig
    return out

