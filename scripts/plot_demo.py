#!/usr/bin/env python3
"""Plots for scripts/demo: our simulator against MuJoCo, and the initial jump and hop.

  python3 scripts/plot_demo.py OUT_DIR REFERENCE_DIR
"""
import csv
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def load(path):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return {k: [float(r[k]) for r in rows] for k in rows[0]}


def sim_vs_mujoco(out, ref):
    for case, cols in [("flight_passive", ["phi_hip", "phi_knee", "phi_mot_hip", "phi_mot_knee"]),
                       ("drop_hold", ["z", "phi_hip", "phi_knee", "f_normal"])]:
        ours = load(os.path.join(out, f"{case}.csv"))
        theirs = load(os.path.join(ref, f"{case}.csv"))
        fig, axes = plt.subplots(len(cols), 1, figsize=(8, 2.2 * len(cols)), sharex=True)
        for ax, c in zip(axes, cols):
            ax.plot(theirs["t"], theirs[c], label="MuJoCo 4.0.1 (RK4, 1e-5 s)", lw=2.5, alpha=0.5)
            ax.plot(ours["t"], ours[c], label="ours (semi-implicit Euler)", lw=1)
            ax.set_ylabel(c)
            ax.grid(alpha=0.3)
        axes[0].legend(fontsize=8)
        axes[0].set_title(f"{case}: our simulator against MuJoCo")
        axes[-1].set_xlabel("t [s]")
        fig.tight_layout()
        fig.savefig(os.path.join(out, f"{case}_vs_mujoco.png"), dpi=110)
        plt.close(fig)


def jump(out):
    d = load(os.path.join(out, "jump_initial.csv"))
    fig, (a, b) = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    a.plot(d["t"], d["z"], label="base z")
    a.plot(d["t"], d["z_foot"], label="foot z")
    thrust = [t for t, p in zip(d["t"], d["phase"]) if p == 1]
    if thrust:
        a.axvspan(thrust[0], thrust[-1], alpha=0.15, label="thrust (policy)")
    a.set_ylabel("height [m]")
    a.legend(fontsize=8)
    a.grid(alpha=0.3)
    a.set_title("initial (hand-made) jump from rest, z0 = 0.4 m (cf. paper Fig. 5)")
    b.plot(d["t"], d["tau_spring_hip"], label="hip spring torque")
    b.plot(d["t"], d["tau_spring_knee"], label="knee spring torque")
    b.set_ylabel("torque [Nm]")
    b.set_xlabel("t [s]")
    b.legend(fontsize=8)
    b.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "jump_initial.png"), dpi=110)
    plt.close(fig)


def hop(out):
    d = load(os.path.join(out, "hop_initial.csv"))
    fig, (a, b, c) = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    a.plot(d["t"], d["z"], label="base z")
    a.plot(d["t"], d["z_foot"], label="foot z")
    a.axhline(0.16, ls="--", color="gray", lw=0.8, label="ĥ_foot = 0.16 m")
    a.set_ylabel("height [m]")
    a.legend(fontsize=8)
    a.grid(alpha=0.3)
    a.set_title("periodic hopping, initial policy (l_td = 0.35 m, c_z = 1000 N/m)")
    b.plot(d["t"], d["x"], label="base x")
    b.set_ylabel("x [m]")
    b.grid(alpha=0.3)
    stance = [e if p == 6 else float("nan") for e, p in zip(d["eta"], d["phase"])]
    c.plot(d["t"], stance, label="η in stance")
    c.set_ylabel("η")
    c.set_xlabel("t [s]")
    c.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "hop_initial.png"), dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    out, ref = sys.argv[1], sys.argv[2]
    sim_vs_mujoco(out, ref)
    jump(out)
    hop(out)
