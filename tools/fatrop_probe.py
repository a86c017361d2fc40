#!/usr/bin/env python3
"""Probe (issue #23, docs/core_study.md "Ninth step"): step 2 of a paper case as a stage-wise
NLP that fatrop (CasADi's structure-exploiting interior point, Riccati recursion) accepts, and
the same NLP solved by IPOPT.

One stage per segment of ``hp_chebyshev`` (NODES nodes, DEG intervals per segment): the stage's
state is (the segment's first node's x and u, t_f), its controls the segment's other nodes' x and
u; the gap-closing rows x_{k+1} - (last node's x, u, t_f) = 0 carry t_f and the shared join node
into the next stage, so every row and the objective's every term touch one stage and the
Lagrangian's Hessian is block-diagonal by stage, as fatrop's interface requires. The stage's
path rows are its collocation defects, clearances (CLEARANCE=pairs or smooth_min), between-node
bounds; the last stage carries the terminal rows and the Mayer term. Step 1 is the planner's,
its solution interpolated onto the nodes is the guess. Everything is expanded SX in CasADi's
virtual machine (evaluation times are not the compiled pipeline's; fatrop's
``compute_sd_time`` is its linear algebra).

    CASE=paper_sc_target CLEARANCE=smooth_min .venv/bin/python tools/fatrop_probe.py

Measured 2026-12-24 (S/C): fatrop's linear algebra 4.4 ms per iteration with the smooth-minimum
rows (15 ms with the pair rows), but it did not converge from the step-1 solution (206-501
iterations, stalled near step 1's t_f, J 2.33) where IPOPT on the same NLP converged in 66
(smooth minimum) and 122 (pairs) iterations.
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import casadi as ca
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from ff_planner.model import load_chaser
from ff_planner.ocp.assembled import terminal_rows
from ff_planner.ocp.bounds import row_bounds
from ff_planner.paths import config_dir
from ff_planner.planner import default_tf_guess
from ff_planner.scenario import load_scenario, request_from_scenario
from ff_planner.service import PlannerSettings, PlanningService
from ff_planner.transcription.chebyshev_lobatto import (
    barycentric_weights,
    chebyshev_lobatto_points,
    clenshaw_curtis_weights,
    differentiation_matrix,
)
from ff_planner.transcription.hp_chebyshev import HPChebyshev

CASE = os.environ.get("CASE", "paper_sc_target")
NODES, DEG = int(os.environ.get("NODES", "36")), int(os.environ.get("DEG", "7"))
SOLVERS = os.environ.get("SOLVERS", "fatrop,ipopt").split(",")
sc = load_scenario(config_dir() / "scenarios" / f"{CASE}.yaml")
chaser = load_chaser(sc.chaser.urdf, sc.chaser.root_joint, sc.chaser.grasp_frame)
settings = PlannerSettings(nodes=sc.problem.nodes, step1_nodes=sc.problem.step1_nodes)
service = PlanningService(chaser, settings)
service.warm_up()
planner = service.planner
problem = planner.problem
layout = problem.layout
request = request_from_scenario(sc, chaser)
prep = planner.prepare(request)
tf0 = request.tf_guess_s or default_tf_guess(request.tf_min_s, request.tf_max_s)
nlp1 = planner.nlp(settings.step1_key)
args = (prep.bounds, prep.p_target, prep.kappa, prep.margin)
nu, nx = layout.nu, layout.nx
X1 = planner.coasting_guess(prep.x0, prep.p_target, nlp1.transcription.tau, tf0)
s1 = nlp1.solve(*args, X1, np.zeros((nu, nlp1.N)), tf0)
print(f"{CASE}: step 1 {s1.iterations} it tf {s1.tf:.3f}", flush=True)
tr = HPChebyshev(NODES, DEG)
X2 = s1.X @ nlp1.transcription.interpolation_matrix(tr.tau).T
U2 = s1.U @ nlp1.transcription.control_interpolation_matrix(tr.tau).T
b = prep.bounds
p_target = ca.MX.sym("p", problem.n_target)
kappa = ca.MX.sym("kappa", 3)
margin = ca.MX.sym("margin")
params = ca.vertcat(p_target, kappa, margin)
K = len(tr.segment_intervals)
arm = slice(layout.arm_s.start, nx)
w, lbw, ubw, w0 = [], [], [], []
g, lbg, ubg = [], [], []
nxs, nus, ngs = [], [], []
J = 0
S = [ca.MX.sym(f"s{k}", nx + nu + 1) for k in range(K + 1)]
first = tr.segment_first_node


def sbounds(k: int) -> tuple[np.ndarray, np.ndarray]:
    lo = np.concatenate([b.x_lower, -b.u_limit, [b.tf_min]])
    hi = np.concatenate([b.x_upper, b.u_limit, [b.tf_max]])
    if k == 0:
        lo[:nx] = hi[:nx] = b.x0
    return lo, hi


def sguess(node: int) -> np.ndarray:
    return np.concatenate([X2[:, node], U2[:, node], [s1.tf]])


for k in range(K):
    n = tr.segment_intervals[k]
    C = ca.MX.sym(f"c{k}", n * (nx + nu))
    Xk = ca.reshape(C[: n * nx], nx, n)
    Uk = ca.reshape(C[n * nx :], nu, n)
    sk = S[k]
    xa, ua, T = sk[:nx], sk[nx : nx + nu], sk[-1]
    Xs = ca.horzcat(xa, Xk)
    Us = ca.horzcat(ua, Uk)
    nodes = first[k] + np.arange(n + 1)
    lo, hi = sbounds(k)
    w += [sk, C]
    lbw += [lo, np.concatenate([np.tile(b.x_lower, n), np.tile(-b.u_limit, n)])]
    ubw += [hi, np.concatenate([np.tile(b.x_upper, n), np.tile(b.u_limit, n)])]
    w0 += [sguess(nodes[0]), np.concatenate([X2[:, nodes[1:]].ravel(order="F"), U2[:, nodes[1:]].ravel(order="F")])]
    nxs.append(nx + nu + 1)
    nus.append(n * (nx + nu))
    # gap: s_{k+1} - (x_end, u_end, T)
    g.append(S[k + 1] - ca.vertcat(Xk[:, -1], Uk[:, -1], T))
    lbg.append(np.zeros(nx + nu + 1))
    ubg.append(np.zeros(nx + nu + 1))
    a, h = tr.segment_bounds[k], tr.segment_bounds[k + 1] - tr.segment_bounds[k]
    s_loc, bw = chebyshev_lobatto_points(n + 1), barycentric_weights(n + 1)
    D = differentiation_matrix(s_loc, bw)
    P = ca.repmat(p_target, 1, n + 1)
    F = problem.dynamics.map(n + 1)(Xs, Us, P)
    path = [ca.vec(Xs @ ca.DM(D.T) - (0.5 * h) * T * F)]
    pl, pu = [np.zeros(nx * (n + 1))], [np.zeros(nx * (n + 1))]
    tau_nodes = tr.tau[nodes]
    sel = slice(0, n + 1) if k == 0 else slice(1, n + 1)
    cnt = (n + 1) if k == 0 else n
    clear = (problem.clearance_min if os.environ.get("CLEARANCE", "pairs") == "smooth_min" else problem.clearance).map(cnt)(
        Xs[:, sel], ca.DM(tau_nodes[sel]).T * T, ca.repmat(T, 1, cnt), ca.repmat(p_target, 1, cnt), ca.repmat(margin, 1, cnt)
    )
    path.append(ca.vec(clear))
    pl.append(np.zeros(clear.numel()))
    pu.append(np.full(clear.numel(), np.inf))
    # between-node rows: three points per interval of the segment
    tl = np.concatenate([tau_nodes[:-1] + f * np.diff(tau_nodes) for f in (0.25, 0.5, 0.75)])
    Wfull = tr.interpolation_matrix(tl)[:, nodes]
    mid_x = Xs[arm, :] @ ca.DM(Wfull.T)
    mid_u = Us @ ca.DM(Wfull.T)
    path += [ca.vec(mid_x), ca.vec(mid_u)]
    pl += [np.tile(b.x_lower[arm], len(tl)), np.tile(-b.u_limit, len(tl))]
    pu += [np.tile(b.x_upper[arm], len(tl)), np.tile(b.u_limit, len(tl))]
    g.append(ca.vertcat(*path))
    lbg.append(np.concatenate(pl))
    ubg.append(np.concatenate(pu))
    ngs.append(sum(e.numel() for e in path))
    wq = 0.5 * h * clenshaw_curtis_weights(n + 1)
    run = problem.bolza_running.map(n + 1)(Xs, Us, ca.repmat(kappa, 1, n + 1))
    J = J + T * (run @ ca.DM(wq))
sK = S[K]
xf, Tf = sK[:nx], sK[-1]
lo, hi = sbounds(K)
w += [sK]
lbw += [lo]
ubw += [hi]
w0 += [sguess(NODES - 1)]
nxs.append(nx + nu + 1)
nus.append(0)
rows = terminal_rows(problem)
tblocks = [(name, row(xf, Tf, p_target)) for name, row in rows.items()]
slices, st = {}, 0
for name, e in tblocks:
    slices[name] = slice(st, st + e.numel())
    st += e.numel()
tl_, tu_ = row_bounds(b, st, {**slices, "clearance": slice(st, st)})
g.append(ca.vertcat(*(e for _, e in tblocks)))
lbg.append(tl_)
ubg.append(tu_)
ngs.append(st)
J = J + problem.bolza_terminal(xf, p_target, kappa)
W = ca.vertcat(*w)
G = ca.vertcat(*g)
lbw_v, ubw_v, w0_v = (np.concatenate(v) for v in (lbw, ubw, w0))
lbg_v, ubg_v = np.concatenate(lbg), np.concatenate(ubg)
pv = np.concatenate([prep.p_target, prep.kappa, [prep.margin]])
print(f"stage-wise NLP: {W.numel()} variables, {G.numel()} rows, K={K}, nx={nxs[0]}, nu={nus[:K]}, ng={ngs}", flush=True)
nlp = {"x": W, "p": params, "f": J, "g": G}
for solver in SOLVERS:
    t0 = time.perf_counter()
    if solver == "fatrop":
        opts = {
            "expand": True,
            "structure_detection": "manual",
            "N": K,
            "nx": nxs,
            "nu": nus,
            "ng": ngs,
            "print_time": False,
            "fatrop": {
                "print_level": int(os.environ.get("PL", "0")),
                "max_iter": 500,
                "tol": 1e-6,
                **json.loads(os.environ.get("FATROP_OPTIONS", "{}")),
            },
        }
    else:
        opts = {"expand": True, "print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes", "ipopt.tol": 1e-6, "ipopt.max_iter": 500}
    S_ = ca.nlpsol(solver, solver, nlp, opts)
    build = time.perf_counter() - t0
    for _ in range(2):  # the second solve is timed
        t0 = time.perf_counter()
        r = S_(x0=w0_v, lbx=lbw_v, ubx=ubw_v, lbg=lbg_v, ubg=ubg_v, p=pv)
        dt = time.perf_counter() - t0
    st = S_.stats()
    x = r["x"].full().ravel()
    viol = max(np.max(lbg_v - r["g"].full().ravel()), np.max(r["g"].full().ravel() - ubg_v), 0)
    extra = ""
    if solver == "fatrop":
        fs = st.get("fatrop", {})
        extra = " ".join(f"{k}={fs[k]:.3f}" for k in ("compute_sd_time", "eval_hess_time", "eval_jac_time", "time_total") if k in fs)
    print(
        f"  {solver}: build {build:.1f} s, {st.get('return_status')} {st.get('iter_count')} it {dt:.3f} s, "
        f"J {float(r['f']):.5f} tf {x[nx + nu]:.4f} viol {viol:.1e} {extra}",
        flush=True,
    )
