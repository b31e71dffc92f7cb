#!/usr/bin/env python3
"""The paper's results (shared/design/learning.md) beside ours, as a Markdown table, from the
run directories `scripts/demo` writes: OUT/{vertical-jump,twin,long-jump,hop}/summary.json and
OUT/twin-transfer.json.

    python3 scripts/results_table.py OUT
"""
import json
import sys
from pathlib import Path


def load(p):
    return json.loads(Path(p).read_text())


def main(out):
    out = Path(out)
    vj = load(out / "vertical-jump/summary.json")
    vc = load(out / "vertical-jump-constant-noise/summary.json")
    tw = load(out / "twin/summary.json")
    tr = load(out / "twin-transfer.json")
    lj = load(out / "long-jump/summary.json")
    hop = load(out / "hop/summary.json")
    mm = lambda m: f"{1e3 * m:.0f}"
    i, f, fs = vj["initial"], vj["final"], vj["final_std"]
    offsets = lambda run: ", ".join(f"{1e3 * s['touchdown_offset_m']:+.0f}"
                                    for s in run["final_per_session"])
    rows = [
        ("vertical jump height (sim)",
         "47 mm initial → 84 mm sim-learned (run on hardware) → 105 mm (learned on hardware)",
         f"{mm(i['jump_height_m'])} mm → {mm(f['jump_height_m'])} ± {mm(fs['jump_height_m'])} mm "
         f"({f['jump_height_m'] / i['jump_height_m']:.1f}×, {vj['sessions']} sessions, "
         f"{vj['rollouts']} rollouts each)"),
        ("touchdown offset |Δx|", "38 → 31 → 3 mm",
         f"{abs(1e3 * i['touchdown_offset_m']):.0f} mm → per session {offsets(vj)} mm "
         f"(σ × {vj['noise_decay']} per update)"),
        ("… with the paper's constant σ", "σ = 1.2 rad/s throughout",
         f"height {mm(vc['final']['jump_height_m'])} ± {mm(vc['final_std']['jump_height_m'])} mm, "
         f"offset per session {offsets(vc)} mm, converged after "
         f"{vc['converged_at_rollout']:.0f} rollouts (max {vc['converged_at_rollout_max']:.0f})"),
        ("countermovement", "the body first lowers, storing energy in the springs",
         f"base lowers {mm(i['countermovement_depth_m'])} → {mm(f['countermovement_depth_m'])} "
         f"± {mm(fs['countermovement_depth_m'])} mm before the push; peak spring energy "
         f"{i['peak_spring_energy_j']:.1f} → {f['peak_spring_energy_j']:.1f} J before lift-off"),
        ("convergence (sim)", "≈ 300 rollouts",
         f"within 5 % of the final cost after {vj['converged_at_rollout']:.0f} rollouts "
         f"(mean; max {vj['converged_at_rollout_max']:.0f})"),
        ("transfer to the robot / twin", "sim policy: 84 mm on hardware (sim: more)",
         f"sim policy on the twin: {mm(tr['jump_height_m'])} mm, offset "
         f"{1e3 * tr['touchdown_offset_m']:+.0f} mm, cost {tr['cost']:+.3f} "
         f"(on the default model {f['cost']:+.3f} ± {fs['cost']:.3f})"),
        ("learning on the robot / twin", "new cost minimum in < 100 rollouts",
         f"{mm(tw['initial']['jump_height_m'])} → {mm(tw['final']['jump_height_m'])} ± "
         f"{mm(tw['final_std']['jump_height_m'])} mm, cost {tw['initial']['cost']:+.3f} → "
         f"{tw['final']['cost']:+.3f} in {tw['rollouts']} rollouts (σ = 0.7 rad/s, "
         f"{tw['sessions']} sessions)"),
    ]
    t = lj["targets"]
    rows.append(("long jumps", "each target within 35 rollouts; −0.4 and 0.6 m not fully reached",
                 "; ".join(f"{x['target_m']:+.1f}→{x['reached_m']:+.2f}" for x in t)
                 + f" m ({t[0]['rollouts']} rollouts per target)"))
    rows.append(("forward vs backward", "forward jumps reach further",
                 f"forward {lj['forward_range_m']:.2f} m, backward {lj['backward_range_m']:.2f} m"))
    hi, hf, hs = hop["initial"], hop["final"], hop["final_std"]
    clr = min(s["min_foot_clearance_m"] for s in hop["final_per_session"])
    rows.append(("hopping: positive motor work per step", "7.0 → 6.1 J (−13 %), 5 sessions",
                 f"{hi['motor_work_per_step_j']:.2f} → {hf['motor_work_per_step_j']:.2f} ± "
                 f"{hs['motor_work_per_step_j']:.2f} J "
                 f"({100 * (hf['motor_work_per_step_j'] / hi['motor_work_per_step_j'] - 1):+.0f} %), "
                 f"lowest evaluated clearance {100 * clr:.1f} cm (ĥ = 16 cm)"))
    cz = hop["c_z"]
    rows.append(("hopping: l_td and c_z(η)", "l_td 35.0 → 29.3 cm; c_z linear → nonlinear",
                 f"l_td {100 * hi['l_td_m']:.1f} → {100 * hf['l_td_m']:.1f} ± {100 * hs['l_td_m']:.1f} cm; "
                 "c_z(η = −1, −0.6, 0, 0.6, 1) "
                 + " / ".join(f"{c['learned_n_per_m']:.0f}" for c in cz if round(10 * c['eta']) in (-10, -6, 0, 6, 10))
                 + f" N/m (initial {cz[0]['initial_n_per_m']:.0f})"))
    print("| result | paper | ours (this run) |")
    print("|---|---|---|")
    for r in rows:
        print("| " + " | ".join(r) + " |")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "out")
