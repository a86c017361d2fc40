"""IPOPT's five functions of a transcribed capture NLP, assembled from per-node derivatives.

The expanded form (``casadi.nlpsol`` with ``expand``) inlines the dynamics, the clearances and
their derivatives at every node into one SX function per IPOPT callback: for the paper's
30-node Chebyshev step 2 about 2 million instructions and ~300 MB on disk, 2-3 s to load and
more to derive. But every node's contribution has the same form, so this module derives it
once, for one node, and assembles the whole NLP's functions from N calls of it with constant
sparse matrices (the instructions a solve executes are the same; what is stored and loaded is
one node's).

With w = (vec X, vec U, t_f), z_k = (x_k, u_k) the state and control at node k, and the
transcription's linear structure (checked numerically, ``TranscriptionForm``):

  defects     A vec X + t_f B vec F,   F = [f(z_0) ... f(z_{N-1})]  (nx x N)
  quadrature  int_0^t_f g dt = t_f sum_k q_k g(z_k)
  rows        g = (defects, terminal rows r_T(x_{N-1}, t_f), vec c(x_k, tau_k t_f, t_f),
              linear rows G_lin w)     in ``TranscribedNLP``'s block order
  objective   f = phi(x_{N-1}) + t_f sum_k q_k l(z_k) + smoothing term (small, exact in SX)

the Lagrangian lam_f f + lam^T g is a sum of node terms

  L_k(z_k, t_f) = lam_f t_f q_k l(z_k) + t_f mu_k^T f(z_k) + lam_c,k^T c(x_k, tau_k t_f, t_f),
  mu = B^T lam_defects (mu_k: node k's nx entries),

a terminal term lam_f phi + lam_T^T r_T, and a small global remainder (the smoothing term),
so its Hessian is block-arrow: a (z_k, t_f) block per node, the terminal block, the remainder.
Each block is an SX function of one node (``NodeFunctions``); the global Jacobian and Hessian
are sums of the blocks' entries placed by constant 0/1 (or B-weighted) sparse matrices.

``clearance_hessian`` ``gauss_newton`` drops lam_c from L_k, ``objective`` drops mu, lam_c
and lam_T (as ``TranscribedNLP._hessian_without_clearance`` does on the expanded form).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from ff_planner.errors import SettingsError
from ff_planner.ocp.node_code import compilable, compiled_library, load_library, recall, remember
from ff_planner.ocp.problem import CaptureProblem
from ff_planner.transcription.base import Transcription

__all__ = [
    "TranscriptionForm",
    "NodeFunctions",
    "assemble_nlp_functions",
    "compiled_nodes",
    "linear_rows_function",
    "node_functions",
    "terminal_rows",
]

_LINEARITY_TOL = 1e-9


@dataclass(frozen=True)
class TranscriptionForm:
    """The constant matrices of a transcription whose defects are A vec X + t_f B vec F and
    whose quadrature is t_f sum_k q_k g_k (``of`` checks this form and raises otherwise)."""

    A: np.ndarray
    """(nx * n_defect_columns) x (nx * N): the defects' part linear in vec X."""
    B: np.ndarray
    """(nx * n_defect_columns) x (nx * N): the defects' part linear in t_f vec F."""
    q: np.ndarray
    """(N,): quadrature weights on normalised time (int_0^t_f g dt = t_f q . g)."""

    @classmethod
    def of(cls, transcription: Transcription, nx: int) -> TranscriptionForm:
        """Read A, B and q off the transcription's own ``defects`` and ``integral`` (by
        differentiating them at t_f = 1) and check, at random X, F and two t_f, that they
        reproduce both exactly. Raises SettingsError if the transcription is not of this form."""
        N = transcription.nodes
        X = ca.MX.sym("X", nx, N)
        F = ca.MX.sym("F", nx, N)
        tf = ca.MX.sym("tf")
        d = ca.vec(transcription.defects(X, F, tf))
        jac = ca.Function("defect_form", [tf], [ca.jacobian(d, ca.vec(X)), ca.jacobian(d, ca.vec(F))])
        A, B = (np.asarray(ca.DM(m).full()) for m in jac(1.0))
        g = ca.MX.sym("g", 1, N)
        qf = ca.Function("quadrature_form", [tf], [ca.jacobian(transcription.integral(g, tf), ca.vec(g))])
        q = np.asarray(ca.DM(qf(1.0)).full()).ravel()
        check = ca.Function("form_check", [X, F, tf, g], [d, transcription.integral(g, tf)])
        rng = np.random.default_rng(0)
        for t in (0.7, 3.1):
            Xn, Fn, gn = rng.normal(size=(nx, N)), rng.normal(size=(nx, N)), rng.normal(size=(1, N))
            dn, In = (np.asarray(ca.DM(v).full()).ravel() for v in check(Xn, Fn, t, gn))
            want_d = A @ Xn.ravel(order="F") + t * (B @ Fn.ravel(order="F"))
            want_I = t * float(q @ gn.ravel())
            scale = 1.0 + float(np.max(np.abs(dn)))
            if np.max(np.abs(dn - want_d)) > _LINEARITY_TOL * scale or abs(float(In[0]) - want_I) > _LINEARITY_TOL * (1 + abs(want_I)):
                raise SettingsError(
                    f"transcription {transcription.name!r}: its defects are not A vec X + t_f B vec F "
                    "(or its quadrature not t_f q . g); it cannot be assembled node by node"
                )
        return cls(A=A, B=B, q=q)


class _Placement:
    """A sparse matrix whose nonzeros are weighted sums of entries of MX vectors (sources):
    ``source`` adds a vector, ``add`` says where its entries go (summed where several land on
    one entry), ``matrix`` is the MX matrix, nonzeros = S @ (the sources stacked), S constant."""

    def __init__(self, shape: tuple[int, int]) -> None:
        self.shape = shape
        self._sources: list[ca.MX] = []
        self._n_src = 0
        self._rows: list[np.ndarray] = []
        self._cols: list[np.ndarray] = []
        self._src: list[np.ndarray] = []
        self._coef: list[np.ndarray] = []

    def source(self, values: ca.MX) -> int:
        """Add a column of values; returns the index of its first entry among all sources."""
        start = self._n_src
        self._sources.append(ca.vec(values))  # (M.nz[:] of a row vector is a row)
        self._n_src += values.numel()
        return start

    def add(self, rows: np.ndarray, cols: np.ndarray, src: np.ndarray, coef: np.ndarray | float = 1.0) -> None:
        """Source entry src[i] goes to (rows[i], cols[i]), times coef[i]."""
        rows, cols, src = (np.asarray(a, dtype=np.int64).ravel() for a in (rows, cols, src))
        c = np.broadcast_to(np.asarray(coef, dtype=float), rows.shape).ravel()
        keep = c != 0.0
        self._rows.append(rows[keep])
        self._cols.append(cols[keep])
        self._src.append(src[keep])
        self._coef.append(c[keep])

    def matrix(self) -> ca.MX:
        rows, cols = np.concatenate(self._rows), np.concatenate(self._cols)
        src, coef = np.concatenate(self._src), np.concatenate(self._coef)
        nrow, ncol = self.shape
        keys, target = np.unique(cols * nrow + rows, return_inverse=True)  # column-major order
        t_rows, t_cols = keys % nrow, keys // nrow
        sp = ca.Sparsity.triplet(nrow, ncol, t_rows.tolist(), t_cols.tolist())
        got_r, got_c = _nz_triplets(sp)
        if not (np.array_equal(got_r, t_rows) and np.array_equal(got_c, t_cols)):
            raise AssertionError("the assembled sparsity's nonzero order is not column-major")
        S = _sparse_dm(target, src, coef, (len(keys), self._n_src))
        return ca.MX(sp, ca.mtimes(S, ca.vertcat(*self._sources)))


def _sparse_dm(rows: np.ndarray, cols: np.ndarray, values: np.ndarray, shape: tuple[int, int]) -> ca.DM:
    """A sparse DM of the triplets, duplicates summed."""
    linear = cols.astype(np.int64) * shape[0] + rows.astype(np.int64)
    keys, inv = np.unique(linear, return_inverse=True)
    summed = np.zeros(len(keys))
    np.add.at(summed, inv, values)
    r, c = (keys % shape[0]).tolist(), (keys // shape[0]).tolist()
    return ca.DM(ca.Sparsity.triplet(shape[0], shape[1], r, c), summed)


LINEAR_BLOCKS = ("control", "mid_arm", "mid_tau")
"""The blocks of g after the clearances: linear in w."""


def linear_rows_function(blocks: Sequence[tuple[str, ca.MX]], X: ca.MX, U: ca.MX, tf: ca.MX) -> ca.Function:
    """w = (vec X, vec U, t_f) -> the rows of g after the clearances (all linear in w), as SX."""
    names = [name for name, _ in blocks]
    tail = names[names.index("clearance") + 1 :]
    if any(n not in LINEAR_BLOCKS for n in tail):
        raise AssertionError(f"rows after the clearances must be linear, got {tail}")
    w = ca.vertcat(ca.vec(X), ca.vec(U), tf)
    rows = [e for name, e in blocks if name in tail]
    out = ca.vertcat(*rows) if rows else ca.MX(0, 1)
    return ca.Function("linear_rows", [w], [out]).expand()


@dataclass(frozen=True)
class NodeFunctions:
    """One node's functions (module text), SX or compiled:

    * ``values``: (z, t_f, p, kappa, margin, tau_k) -> (f(z), c(x, tau_k t_f, t_f));
    * ``jacobian``: the same inputs -> (df/dz, dc/d(z, t_f));
    * ``hessian``: (..., q_k, lam_f, mu_k, lam_c) -> upper triangle of d2 L_k / d(z, t_f)2."""

    values: ca.Function
    jacobian: ca.Function
    hessian: ca.Function

    def as_tuple(self) -> tuple[ca.Function, ca.Function, ca.Function]:
        return (self.values, self.jacobian, self.hessian)


def node_functions(problem: CaptureProblem, objective: str, *, clearance_hessian: str, clearance_rows: str) -> NodeFunctions:
    """One node's SX functions (``NodeFunctions``) for this objective and these rows."""
    layout = problem.layout
    nx, nu = layout.nx, layout.nu
    nz = nx + nu
    n_t = problem.n_target
    z = ca.SX.sym("z", nz)
    x, u = z[:nx], z[nx:]
    tf = ca.SX.sym("tf")
    pt = ca.SX.sym("p_target", n_t)
    kappa = ca.SX.sym("kappa", 3)
    margin = ca.SX.sym("margin")
    tau_k, q_k = ca.SX.sym("tau_k"), ca.SX.sym("q_k")
    lam_f = ca.SX.sym("lam_f")
    mu = ca.SX.sym("mu", nx)
    clearance = problem.clearance if clearance_rows == "pairs" else problem.clearance_min
    nc = clearance.size1_out(0)
    lam_c = ca.SX.sym("lam_c", nc)
    f_dyn = problem.dynamics(x, u, pt)
    c_k = clearance(x, tau_k * tf, tf, pt, margin)
    running = problem.torque_cost(u) if objective == "min_torque" else problem.bolza_running(x, u, kappa)
    zt = ca.vertcat(z, tf)
    node_in = [z, tf, pt, kappa, margin, tau_k]
    node_values = ca.Function("node_values", node_in, [f_dyn, c_k])
    node_jac = ca.Function("node_jac", node_in, [ca.jacobian(f_dyn, z), ca.jacobian(c_k, zt)])
    keep_rows = 0.0 if clearance_hessian == "objective" else 1.0
    keep_clear = 1.0 if clearance_hessian == "exact" else 0.0
    L_k = lam_f * tf * q_k * running + keep_rows * tf * ca.dot(mu, f_dyn) + keep_clear * ca.dot(lam_c, c_k)
    node_hess = ca.Function("node_hess", [*node_in, q_k, lam_f, mu, lam_c], [ca.triu(ca.hessian(L_k, zt)[0])])
    return NodeFunctions(node_values, node_jac, node_hess)


def compiled_nodes(
    nodes: NodeFunctions, directory: Path, on_build: Callable[[str], None] | None = None, *, build: bool = True, recipe: str | None = None
) -> NodeFunctions | None:
    """``nodes`` compiled (``ff_planner.ocp.node_code``, one after the other), each kept as it is
    where it cannot be (too large, no compiler); None when none is compiled (or, with ``build``
    false, when one that can be is not compiled yet). All compiled, they are recorded under
    ``recipe`` (if given) for ``recalled_nodes``."""
    functions = nodes.as_tuple()
    libs = [compiled_library(f, directory, on_build, build=build) for f in functions]
    done = [None if lib is None else load_library(f.name(), lib, on_build) for f, lib in zip(functions, libs, strict=True)]
    pending = any(c is None and compilable(f) for f, c in zip(functions, done, strict=True))
    if all(c is None for c in done) or (not build and pending):
        return None
    if recipe is not None and all(c is not None for c in done):
        remember(directory, recipe, [(f.name(), lib) for f, lib in zip(functions, libs, strict=True) if lib is not None])
    return NodeFunctions(*(c if c is not None else f for f, c in zip(functions, done, strict=True)))


def recalled_nodes(directory: Path, recipe: str, on_build: Callable[[str], None] | None = None) -> NodeFunctions | None:
    """The compiled node functions recorded under ``recipe`` (``node_code.recall``), nothing
    derived; None if they are not all there."""
    functions = recall(directory, recipe, on_build)
    return None if functions is None or len(functions) != 3 else NodeFunctions(*functions)


def assemble_nlp_functions(
    problem: CaptureProblem,
    transcription: Transcription,
    objective: str,
    *,
    smoothing: float,
    clearance_hessian: str,
    clearance_rows: str,
    row_blocks: Sequence[tuple[str, int]],
    linear_rows: ca.Function,
    nodes: NodeFunctions | None = None,
) -> dict[str, ca.Function]:
    """``nlp_f``, ``nlp_g``, ``nlp_grad_f``, ``nlp_jac_g`` and ``nlp_hess_l`` (CasADi's names
    and signatures for IPOPT, as ``TranscribedNLP`` builds them expanded) of the capture NLP
    on ``transcription``, assembled from one node's SX derivatives (module text).

    ``row_blocks``: (name, size) of every block of g in ``TranscribedNLP``'s order; the blocks
    after ``clearance`` are linear in w and given by ``linear_rows`` (w -> those rows, SX).
    ``nodes``: the node's functions (``node_functions``, or compiled ones of the same
    signatures: ``compiled_nodes``); None: made here, in CasADi's virtual machine."""
    layout = problem.layout
    nx, nu, N = layout.nx, layout.nu, transcription.nodes
    nz = nx + nu
    nX, nU = nx * N, nu * N
    nw = nX + nU + 1
    n_t = problem.n_target
    n_p = n_t + 3 + 1
    form = TranscriptionForm.of(transcription, nx)
    tau = np.asarray(transcription.tau, dtype=float)
    n_def = form.A.shape[0]

    if nodes is None:
        nodes = node_functions(problem, objective, clearance_hessian=clearance_hessian, clearance_rows=clearance_rows)
    node_values, node_jac, node_hess = nodes.values, nodes.jacobian, nodes.hessian
    nc = node_values.size1_out(1)
    # the terminal node's and the cost's symbols
    x = ca.SX.sym("x", nx)
    tf = ca.SX.sym("tf")
    pt = ca.SX.sym("p_target", n_t)
    kappa = ca.SX.sym("kappa", 3)
    lam_f = ca.SX.sym("lam_f")
    z = ca.SX.sym("z", nz)
    running = problem.torque_cost(z[nx:]) if objective == "min_torque" else problem.bolza_running(z[:nx], z[nx:], kappa)
    node_cost = ca.Function("node_cost", [z, kappa], [ca.densify(running), ca.densify(ca.gradient(running, z))])
    keep_rows = 0.0 if clearance_hessian == "objective" else 1.0

    # -- the terminal node's rows and cost, in SX -------------------------------------------
    table = terminal_rows(problem)
    rows_T = ca.vertcat(*[table[name](x, tf, pt) for name, _ in row_blocks if name in table])
    nT = rows_T.numel()
    phi = problem.bolza_terminal(x, pt, kappa) if objective == "bolza" else ca.SX(0)
    xt = ca.vertcat(x, tf)
    lam_T = ca.SX.sym("lam_T", nT)
    term_in = [x, tf, pt, kappa]
    terminal = ca.Function("terminal", term_in, [rows_T, phi, ca.jacobian(rows_T, xt), ca.densify(ca.gradient(phi, x))])
    L_T = lam_f * phi + keep_rows * ca.dot(lam_T, rows_T)
    terminal_hess = ca.Function("terminal_hess", [*term_in, lam_f, lam_T], [ca.triu(ca.hessian(L_T, xt)[0])])

    # -- the smoothing term, global but small (quadratic in U over t_f), in SX ---------------
    U_s = ca.SX.sym("U", nu, N)
    tf_s = ca.SX.sym("tf")
    if smoothing > 0:
        dtau = ca.DM(np.diff(tau)).T
        smooth = smoothing * ca.sum2(ca.sum1(ca.diff(U_s, 1, 1) ** 2) / dtau) / tf_s
    else:
        smooth = ca.SX(0)
    ut = ca.vertcat(ca.vec(U_s), tf_s)
    smooth_f = ca.Function("smooth", [ut], [smooth, ca.densify(ca.gradient(smooth, ut))])
    smooth_hess = ca.Function("smooth_hess", [ut], [ca.triu(ca.hessian(smooth, ut)[0])])

    # -- the whole NLP, in MX ------------------------------------------------------------------
    w = ca.MX.sym("x", nw)
    p = ca.MX.sym("p", n_p)
    lf = ca.MX.sym("lam_f")
    X = ca.reshape(w[:nX], nx, N)
    U = ca.reshape(w[nX : nX + nU], nu, N)
    tfm = w[nw - 1]
    p_target, kap, marg = p[:n_t], p[n_t : n_t + 3], p[n_t + 3]
    Z = ca.vertcat(X, U)
    node_args = [Z, ca.repmat(tfm, 1, N), ca.repmat(p_target, 1, N), ca.repmat(kap, 1, N), ca.repmat(marg, 1, N), ca.DM(tau).T]
    Fv, Cv = node_values.map(N)(*node_args)
    Rv, gR = node_cost.map(N)(Z, ca.repmat(kap, 1, N))
    xf = X[:, N - 1]
    rT, phiT, JT, gphi = terminal(xf, tfm, p_target, kap)
    us = ca.vertcat(w[nX : nX + nU], tfm)
    sm, gsm = smooth_f(us)
    q = ca.DM(form.q).T
    f_expr = phiT + tfm * ca.mtimes(Rv, q.T) + sm
    A, B = ca.sparsify(ca.DM(form.A)), ca.sparsify(ca.DM(form.B))
    defects = ca.mtimes(A, w[:nX]) + tfm * ca.mtimes(B, ca.vec(Fv))
    g_expr = ca.vertcat(defects, rT, ca.vec(Cv), linear_rows(w))
    ng = sum(n for _, n in row_blocks)
    if g_expr.numel() != ng:
        raise AssertionError(f"assembled rows {g_expr.numel()} != {ng}")
    nlp_f = ca.Function("nlp_f", [w, p], [f_expr], ["x", "p"], ["f"])
    nlp_g = ca.Function("nlp_g", [w, p], [g_expr], ["x", "p"], ["g"])

    # gradient of f: node entries t_f q_k grad l(z_k), terminal grad phi on x_{N-1}, t_f entry
    Jf_dyn, Jc = node_jac.map(N)(*node_args)
    x_index = np.arange(nX).reshape(N, nx)  # x_index[k] = w indices of x_k
    u_index = nX + np.arange(nU).reshape(N, nu)
    z_index = np.hstack([x_index, u_index])  # (N, nz)
    tf_index = nw - 1
    grad_nodes = gR * ca.repmat(tfm * q, nz, 1)  # nz x N, dense
    perm = _sparse_dm(z_index.T.ravel(order="F"), np.arange(nz * N), np.ones(nz * N), (nw, nz * N))
    grad = ca.mtimes(perm, ca.vec(grad_nodes))
    grad = grad + ca.vertcat(ca.MX.zeros((N - 1) * nx), gphi, ca.MX.zeros(nU + 1))
    grad = grad + ca.vertcat(ca.MX.zeros(nX), gsm)
    grad = grad + ca.vertcat(ca.MX.zeros(nw - 1), ca.mtimes(Rv, q.T))
    nlp_grad_f = ca.Function("nlp_grad_f", [w, p], [f_expr, grad], ["x", "p"], ["f", "grad_f_x"])

    # Jacobian of g: constant linear parts + placed node and terminal blocks
    jac = _Placement((ng, nw))
    one = jac.source(ca.MX(ca.DM.ones(1)))
    # defects: t_f B (block-diagonal node Jacobians of f) and the t_f column B vec F
    Bm = form.B
    jr, jc = _nz_triplets(node_jac.sparsity_out(0))  # f's Jacobian on z: nonzero m at (i, j)
    s0 = jac.source(tfm * Jf_dyn.nz[:])
    nnz_f = len(jr)
    for k in range(N):
        for m in range(nnz_f):
            i, j = int(jr[m]), int(jc[m])
            rows = np.flatnonzero(Bm[:, k * nx + i])
            jac.add(rows, np.full(len(rows), z_index[k, j]), np.full(len(rows), s0 + k * nnz_f + m), Bm[rows, k * nx + i])
    br, bcol = np.nonzero(Bm)
    s1 = jac.source(ca.vec(Fv))
    jac.add(br, np.full_like(br, tf_index), s1 + bcol, Bm[br, bcol])
    A_r, A_c = np.nonzero(form.A)
    jac.add(A_r, A_c, np.full_like(A_r, one), form.A[A_r, A_c])
    # terminal rows on x_{N-1} and t_f
    row_T = n_def
    tr_, tc_ = _nz_triplets(terminal.sparsity_out(2))
    s2 = jac.source(JT.nz[:])
    cols_T = np.concatenate([x_index[N - 1], [tf_index]])
    jac.add(row_T + tr_, cols_T[tc_], s2 + np.arange(len(tr_)))
    # clearance rows: node k's nc rows on (z_k, t_f)
    row_c = row_T + nT
    cr, cc = _nz_triplets(node_jac.sparsity_out(1))
    s3 = jac.source(Jc.nz[:])
    for k in range(N):
        cols_k = np.concatenate([z_index[k], [tf_index]])
        jac.add(row_c + k * nc + cr, cols_k[cc], s3 + k * len(cr) + np.arange(len(cr)))
    # linear rows: their constant Jacobian G (g = G w), read off the function's values on the unit vectors (0.09 s for the
    # paper's 30-node step 2, where the SX Jacobian took 0.25-0.44 s)
    row_l = row_c + nc * N
    G_lin = ca.sparsify(ca.DM(linear_rows(ca.DM.eye(nw))) - ca.repmat(ca.DM(linear_rows(ca.DM.zeros(nw))), 1, nw))
    if G_lin.nnz():
        lr, lc = _nz_triplets(G_lin.sparsity())
        jac.add(row_l + lr, lc, np.full_like(lr, one), np.asarray(G_lin.nonzeros()))
    nlp_jac_g = ca.Function("nlp_jac_g", [w, p], [g_expr, jac.matrix()], ["x", "p"], ["g", "jac_g_x"])

    # Hessian of the Lagrangian (upper triangle): node blocks, terminal block, smoothing
    lg = ca.MX.sym("lam_g", ng)
    lam_def = lg[:n_def]
    lam_term = lg[n_def : n_def + nT]
    lam_clear = ca.reshape(lg[n_def + nT : n_def + nT + nc * N], nc, N)
    mu_all = ca.reshape(ca.mtimes(B.T, lam_def), nx, N)
    Hn = node_hess.map(N)(*node_args, q, ca.repmat(lf, 1, N), mu_all, lam_clear)
    HT = terminal_hess(xf, tfm, p_target, kap, lf, lam_term)
    hess = _Placement((nw, nw))
    hr, hc = _nz_triplets(node_hess.sparsity_out(0))
    s_n = hess.source(Hn.nz[:])
    for k in range(N):
        _add_upper(hess, np.concatenate([z_index[k], [tf_index]]), hr, hc, s_n + k * len(hr))
    tr2, tc2 = _nz_triplets(terminal_hess.sparsity_out(0))
    if len(tr2):
        s_T = hess.source(HT.nz[:])
        _add_upper(hess, np.concatenate([x_index[N - 1], [tf_index]]), tr2, tc2, s_T)
    sr, sc = _nz_triplets(smooth_hess.sparsity_out(0))
    if len(sr):
        s_s = hess.source(lf * smooth_hess(us).nz[:])
        _add_upper(hess, np.concatenate([u_index.ravel(), [tf_index]]), sr, sc, s_s)  # ut = (vec U, t_f)
    nlp_hess_l = ca.Function("nlp_hess_l", [w, p, lf, lg], [hess.matrix()], ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])
    return {"nlp_f": nlp_f, "nlp_g": nlp_g, "nlp_grad_f": nlp_grad_f, "nlp_jac_g": nlp_jac_g, "nlp_hess_l": nlp_hess_l}


def _add_upper(hess: _Placement, index: np.ndarray, rows: np.ndarray, cols: np.ndarray, start: int) -> None:
    """A block's upper-triangle nonzeros (local ``rows``, ``cols``; sources ``start`` on) placed
    at w indices ``index``, as the global upper triangle (row <= column)."""
    gr, gc = index[rows], index[cols]
    hess.add(np.minimum(gr, gc), np.maximum(gr, gc), start + np.arange(len(rows)))


def _nz_triplets(sp: ca.Sparsity) -> tuple[np.ndarray, np.ndarray]:
    """(rows, columns) of the nonzeros of ``sp`` in CasADi's (column-major) order."""
    r, c = sp.get_triplet()
    return np.asarray(r, dtype=np.int64), np.asarray(c, dtype=np.int64)


def terminal_rows(problem: CaptureProblem) -> dict[str, Callable[[Any, Any, Any], Any]]:
    """The rows of g that are functions of the last node's state and t_f only, by block name, in
    their order in g: (x_{N-1}, t_f, p_target) -> rows (SX or MX alike). ``TranscribedNLP``
    builds its blocks from this table and the assembly its terminal function."""
    return {
        "grasp": problem.grasp_equality,
        "alignment": problem.grasp_alignment,
        "grasp_full": problem.grasp_full,
        "full_alignment": problem.grasp_full_alignment,
        "eq6": lambda x, _tf, p: problem.eq6(x, p),
        "kinetic_energy": lambda x, _tf, p: problem.kinetic_energy(x, p),
    }
