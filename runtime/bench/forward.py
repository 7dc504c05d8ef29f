"""Group 1 of ``ftsmc bench``: forward dynamics of the planar arm (n = 2 point mass, n = 6
distributed mass), the generated C against its contenders, each checked before it is timed."""
from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np

from ..build import BuildError
from .harness import CHECK_TOL, Modes, Skip, TimedC, codegen_c, interleaved, max_rel_err, not_measured, \
    python_sampler, say, trig_calls
from .pinocchio_planar import pinocchio_backend
from .planar import ABLATIONS, ablation, casadi_recursive, lambdify_forward, numpy_forward

FD_MODELS = (("n2", 2, True), ("n6", 6, False))


def fd_inputs(n: int, point_mass: bool, rng: np.random.Generator):
    """A random state and a random valid parameter set of the planar arm."""
    m = rng.uniform(0.5, 2.0, n)
    l = rng.uniform(0.5, 1.5, n)
    p = np.r_[m, l, 9.81] if point_mass else np.r_[m, l, l * rng.uniform(0.2, 0.8, n), rng.uniform(0.01, 0.2, n), 9.81]
    pf = np.r_[rng.uniform(0.0, 0.5, n), rng.uniform(0.03, 0.1), rng.uniform(0.0, 0.3, n)]
    return [rng.uniform(-np.pi, np.pi, n), rng.uniform(-2, 2, n), rng.uniform(-5, 5, n), p, pf]



def bench_forward(modes: Modes, folders: dict, pin_choice: str, work: Path) -> tuple[dict, dict, dict, dict]:
    """fd_ns, fd_check (max relative error against the generated code), fd_ops (CasADi
    instruction counts of the generated C contenders) and notes."""
    fd, check, res_ops, notes = {}, {}, {}, {}
    pin, pin_note = pinocchio_backend(pin_choice)
    notes["pinocchio"] = pin.impl if pin else pin_note
    for key, n, pm in FD_MODELS:
        model = f"arm{n}{'pm' if pm else 'dm'}"
        folder = folders.get(model)
        fig, chk = {}, {}
        fd[key], check[key] = fig, chk
        if folder is None:
            fig["ftsmc"] = not_measured(f"{model} was not generated")
            continue
        say(f"forward dynamics {model}: building and checking the contenders ...")
        c_file = Path(folder) / model / f"{model}_dynamics_forward.c"
        ours = TimedC(c_file, f"{model}_dynamics_forward", [n])
        rng = np.random.default_rng(6)
        cases = [fd_inputs(n, pm, rng) for _ in range(50)]
        timing_inputs = fd_inputs(n, pm, np.random.default_rng(2024))
        py_args = [np.asarray(x, float) for x in timing_inputs]
        ref = lambda *a: ours(*a)[0]
        c_samplers = {"ftsmc": ours.sampler(timing_inputs, modes.sample_s)}
        py_samplers = {}

        ops = res_ops.setdefault(key, {})
        ops["ftsmc"] = {"instructions": int(ca.Function.load(str(c_file.with_suffix(".casadi"))).n_instructions()),
                        "trig_calls": trig_calls(c_file)}

        def c_contender(name: str, f: ca.Function):
            src = codegen_c(f, work / "bench-src" / f.name())
            ops[name] = {"instructions": int(f.n_instructions()), "trig_calls": trig_calls(src)}
            timed = TimedC(src, f.name(), [n])
            return (lambda *a: timed(*a)[0]), (lambda: timed.sampler(timing_inputs, modes.sample_s))

        def pin_contender():
            if pin is None:
                raise Skip(pin_note.removeprefix("not measured: "))
            call = lambda q, dq, tau, p, pf: (pin.build(n, pm, p), pin(q, dq, tau, p, pf))[1]

            def make():
                pin.build(n, pm, timing_inputs[3])
                return pin.sampler(timing_inputs, modes.sample_s, modes.py_sample_s)
            return call, make

        def py_contender(fn):
            return fn, (lambda: python_sampler(fn, py_args, modes.py_sample_s))

        contenders = {"casadi_recursive": lambda: c_contender("casadi_recursive", casadi_recursive(n, pm)),
                      **{k: (lambda k=k: c_contender(k, ablation(n, pm, k))) for k in ABLATIONS},
                      "pinocchio": pin_contender,
                      "lambdify": lambda: py_contender(lambdify_forward(n, pm)),
                      "numpy": lambda: py_contender(numpy_forward(n, pm))}
        for name, make_contender in contenders.items():
            try:
                call, make_sampler = make_contender()
                chk[name] = max_rel_err(ref, call, cases)
                if not chk[name] <= CHECK_TOL:
                    raise Skip(f"disagrees with the generated code (max rel. error {chk[name]:.2e})")
                python = name in ("lambdify", "numpy") or (name == "pinocchio" and not pin.impl.startswith("C++"))
                (py_samplers if python else c_samplers)[name] = make_sampler()
            except (Skip, BuildError, ImportError, OSError, ValueError, RuntimeError) as e:
                fig[name] = not_measured(str(e).splitlines()[0])
        say(f"forward dynamics {model}: timing {', '.join(list(c_samplers) + list(py_samplers))}")
        fig.update(interleaved(c_samplers, modes.repeats))
        fig.update(interleaved(py_samplers, modes.py_repeats))
    return fd, check, res_ops, notes

