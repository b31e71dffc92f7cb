#!/usr/bin/env python3
"""Wall-clock cost of one MuJoCo step of the default leg model, in ns (the MuJoCo half of
scripts/bench-sim-vs-mujoco).

Why: our simulator is a 6-DOF reduced-coordinate model written for this one leg; MuJoCo is
the general-purpose reference (shared/reference/mujoco). This script prices MuJoCo on the
very same model, so the two step costs can be compared at the same substep.

What: the model is imported from make_reference.py's mjcf() (never copied), x free, contact
on, timestep = --substep-s, integrator --integrator (Euler = MuJoCo's semi-implicit Euler, the
scheme our simulator uses). Start: the drop_hold pose (hip 0.6, knee -1.2, motors = joints)
with the foot 1 mm into the ground; a warm-up (--warmup-s of simulated time, default 5 s, at
least 1000 steps); then N steps with ctrl = 0, timed with perf_counter_ns, 5 repeats from the
same post-warm-up state, median ns/step.
Two loops are timed: a Python loop over mujoco.mj_step (which includes the binding's call
overhead; the cost of an empty Python loop calling a trivial function is reported beside it,
not subtracted), and mujoco.rollout, whose step loop runs in C. The headline
"mujoco_ns_per_step" is the rollout figure when rollout works, else the Python-loop figure
("mujoco_method" says which).

Note: with ctrl = 0 the motors are free, so the leg folds under the base within ~0.2 s and
the links (which have no geoms) sink through the floor while the foot stays on it. For the
first ~4 s the foot hops (contact on only ~25-70 % of the steps); after that it stays on the
floor for good, hence the 5 s warm-up: the timed steps then all carry the one foot contact,
which is what the step cost depends on. "ncon_during_timing" is the mean contact count over
the timed steps (from an untimed replay of the same trajectory).

  python3 scripts/mujoco_step_ns.py --substep-s 2.5e-4 --steps 100000 [--integrator RK4]
Prints one JSON line. SHARED_DIR overrides the location of shared/ (default <repo>/../shared).
"""
import argparse
import importlib.util
import json
import os
import statistics
import sys
import time

import mujoco
import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SHARED = os.environ.get("SHARED_DIR") or os.path.join(REPO, "..", "shared")
REPEATS = 5


def load_reference():
    path = os.path.join(SHARED, "reference", "mujoco", "make_reference.py")
    if not os.path.isfile(path):
        sys.exit(f"mujoco_step_ns.py: {path} not found (set SHARED_DIR to the shared/ folder)")
    spec = importlib.util.spec_from_file_location("make_reference", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--substep-s", type=float, required=True)
    ap.add_argument("--steps", type=int, required=True)
    ap.add_argument("--integrator", choices=["Euler", "RK4"], default="Euler")
    ap.add_argument("--warmup-s", type=float, default=5.0, help="simulated warm-up time")
    a = ap.parse_args()
    n = a.steps

    ref = load_reference()
    m = mujoco.MjModel.from_xml_string(ref.mjcf(lock_x=False, contact=True))
    m.opt.timestep = a.substep_s
    m.opt.integrator = getattr(mujoco.mjtIntegrator, "mjINT_" + a.integrator.upper())
    d = mujoco.MjData(m)
    h, k = 0.6, -1.2
    q0 = dict(z=ref.leg_height(h, k) - 0.001, hip=h, knee=k, hip_mot=h, knee_mot=k, x=0.0)
    for name, v in q0.items():
        d.qpos[m.joint(name).qposadr[0]] = v
    d.ctrl[:] = 0.0
    mujoco.mj_forward(m, d)
    for _ in range(max(1000, round(a.warmup_s / a.substep_s))):
        mujoco.mj_step(m, d)

    # snapshot of the post-warm-up state; every timed run starts from it
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    s0 = np.empty(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, s0, spec)
    w0 = d.qacc_warmstart.copy()

    def reset():
        mujoco.mj_setState(m, d, s0, spec)
        d.qacc_warmstart[:] = w0
        d.ctrl[:] = 0.0

    # untimed replay: contact count over exactly the steps that are timed below
    reset()
    ncon = np.empty(n, dtype=np.int32)
    for i in range(n):
        mujoco.mj_step(m, d)
        ncon[i] = d.ncon
    s_end = np.empty_like(s0)
    mujoco.mj_getState(m, d, s_end, spec)

    def per_step(run):
        ts = []
        for _ in range(REPEATS):
            reset()
            t0 = time.perf_counter_ns()
            run()
            ts.append((time.perf_counter_ns() - t0) / n)
        return statistics.median(ts)

    step = mujoco.mj_step

    def py_loop():
        for _ in range(n):
            step(m, d)

    def trivial(_m, _d):
        pass

    def empty_loop():
        for _ in range(n):
            trivial(m, d)

    py_ns = per_step(py_loop)
    overhead_ns = per_step(empty_loop)

    out = dict(mujoco_version=mujoco.__version__, integrator=a.integrator, substep_s=a.substep_s,
               steps=n, repeats=REPEATS, warmup_s=a.warmup_s, mujoco_python_loop_ns_per_step=py_ns,
               python_call_overhead_ns=overhead_ns, ncon_during_timing=float(ncon.mean()),
               contact_step_fraction=float((ncon > 0).mean()))

    roll_ns, roll_err = None, None
    try:
        from mujoco import rollout
        ctrl = np.zeros((1, n, m.nu))
        state = np.empty((1, n, s0.size))
        sens = np.empty((1, n, m.nsensordata))

        def c_loop():
            rollout.rollout(m, d, s0[None], ctrl, nstep=n, initial_warmstart=w0[None],
                            state=state, sensordata=sens)

        roll_ns = per_step(c_loop)
        # the C loop must follow the same trajectory as the Python loop
        out["rollout_vs_python_final_state_maxdiff"] = float(np.abs(state[0, -1] - s_end).max())
    except Exception as e:  # noqa: BLE001 - rollout is optional; report why it was not used
        roll_err = f"{type(e).__name__}: {e}"

    if roll_ns is not None:
        out.update(mujoco_rollout_ns_per_step=roll_ns, mujoco_ns_per_step=roll_ns,
                   mujoco_method="rollout (C loop)")
    else:
        out.update(mujoco_ns_per_step=py_ns, mujoco_method="python mj_step loop",
                   rollout_error=roll_err)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
