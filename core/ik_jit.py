"""Compiled Levenberg-Marquardt for all-revolute chains (numba), the kernels behind :mod:`.ik_numeric`.

Numerical IK here is bound by per-call overhead, not arithmetic: one LM iteration of a 7-joint arm
is a few hundred floating-point operations, but pinocchio's Python bindings or numpy's batched
calls cost microseconds each, tens of them per iteration. These kernels run the same iterations as
:meth:`ik_numeric.PinocchioArm.solve` (one target, seeds in turn) and :func:`ik_numeric.solve_batch`
(many targets, one row at a time) as compiled scalar loops:

- FK by the product of exponentials with the chain's space-frame screw axes (``(omega, v)``; a
  revolute joint as its unit axis ``w`` and a point ``pt`` on it at q = 0) and home pose ``M``;
  joint i turns the frame so far by Rodrigues' ``E = I + sin(q) W + (1 - cos(q)) W^2`` about its
  point, so ``R <- R E`` and ``p <- (R pt + p) - R E pt``;
- the Jacobian of the tip point in base-aligned axes, rows ``(omega, v)``: column i is
  ``(w_i, w_i x (p_tip - a_i))`` with ``w_i``, ``a_i`` joint i's current axis and point;
- the step in the dual form ``J^T (J J^T + lam I)^-1 e`` (the 6 x 6 system in scalars, by an unrolled
  L D L^T factorisation).

numba is imported only when :func:`kernels` is first called: ~0.2 s of CPU to import and ~0.45 s to
load the two solvers from numba's cache, once per process; compiling them, once per machine (or
after this file's kernels change), ~12 s. Where numba is missing, :func:`kernels` returns None and the callers
keep their numpy and pinocchio paths. Residuals are the callers' to check: these kernels only
propose joints (:func:`ik_numeric.solve_one` FK-checks every answer with pinocchio).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


@dataclass(frozen=True)
class JitChain:
    """A chain of revolute joints as the kernels take it: unit axes ``w`` (n, 3) and a point on each
    ``pt`` (n, 3) at q = 0, the home rotation ``MR`` (3, 3) and position ``Mp`` (3,) of the tip, and
    the joint limits (n,), all in the chain's base frame, C-contiguous float64."""

    w: Array
    pt: Array
    MR: Array
    Mp: Array
    lower: Array
    upper: Array

    @classmethod
    def from_chain(cls, chain) -> JitChain:
        """From a :class:`kinematics.Chain`; ``ValueError`` when a joint is prismatic (or an axis is
        not a unit vector: the kernels' Rodrigues formula assumes one)."""
        S = np.asarray(chain.Slist, dtype=float)
        if np.any(np.abs(np.einsum("ij,ij->j", S[:3], S[:3]) - 1.0) > 1e-12):
            raise ValueError("JitChain: revolute joints with unit axes only")
        c = np.ascontiguousarray
        return cls(c(S[:3].T), c(np.asarray(chain.joint_points, dtype=float)), c(chain.M[:3, :3], dtype=float),
                   c(chain.M[:3, 3], dtype=float), c(chain.lower, dtype=float), c(chain.upper, dtype=float))

    @property
    def args(self) -> tuple[Array, ...]:
        return self.w, self.pt, self.MR, self.Mp, self.lower, self.upper


_KERNELS: dict | None = None
_TRIED = False


def kernels() -> dict | None:
    """The compiled kernels (a dict of name -> numba dispatcher), or None where numba cannot be
    imported or the two solvers fail to compile or to solve a one-joint target (with a warning).
    The first call imports numba and compiles the solvers, or loads them from numba's on-disk cache
    (``cache=True``: compiled once per machine, ~12 s of CPU; loaded in ~0.2 s)."""
    global _KERNELS, _TRIED
    if not _TRIED:
        _TRIED = True
        try:
            from . import _ik_kernels as kern
        except ImportError:  # numba (or llvmlite) missing
            _KERNELS = None
        else:
            _KERNELS = {name: getattr(kern, name) for name in ("lm", "first_success", "solve_rows", "fk_jacobian", "log_error")}
            try:  # compile (or load) the two solvers now, on a one-joint chain: the same types as any chain's
                _warm_up(_KERNELS)
            except Exception as exc:  # noqa: BLE001 (a compiler that fails here must not take IK down with it)
                warnings.warn(f"numba could not compile the IK kernels ({type(exc).__name__}: {exc}); "
                              "numerical IK runs through pinocchio and numpy", RuntimeWarning, stacklevel=2)
                _KERNELS = None
    return _KERNELS


def _warm_up(k: dict) -> None:
    w, pt = np.array([[0.0, 0.0, 1.0]]), np.zeros((1, 3))
    MR, Mp, lo, hi = np.eye(3), np.array([1.0, 0.0, 0.0]), np.array([-3.0]), np.array([3.0])
    R_t, p_t = np.eye(3), np.array([1.0, 0.0, 0.0])
    q, e = np.empty(1), np.empty(6)
    if k["first_success"](w, pt, MR, Mp, lo, hi, R_t, p_t, np.array([[0.5]]), 20, 0.5, 0.1, 1e-8, 1e-8, 1e-6,
                          1e-4, 6, 3, 0.5, 1e-6, q, e) != 0:
        raise RuntimeError("the compiled LM missed a one-joint target")
    Q, pe, re = np.empty((1, 1)), np.empty(1), np.empty(1)
    k["solve_rows"](w, pt, MR, Mp, lo, hi, R_t[None], p_t[None], np.array([[0.5]]), 25, 0.4, 0.1, 2.5e-9, Q, pe, re)
    if not pe[0] < 1e-3:
        raise RuntimeError("the compiled batched LM missed a one-joint target")


def fk_jacobian(jc: JitChain, q: Array) -> tuple[Array, Array]:
    """``T_base_tip`` (4, 4) at joints ``q`` (n,) and the Jacobian (6, n) of the tip point in base
    axes, rows ``(omega, v)``, by the compiled kernel (RuntimeError where numba is missing)."""
    k = kernels()
    if k is None:
        raise RuntimeError("numba is not installed")
    q = np.ascontiguousarray(q, dtype=float)
    J = np.empty((6, q.size))
    T = k["fk_jacobian"](jc.w, jc.pt, jc.MR, jc.Mp, q, J)
    return T, J


__all__ = ["JitChain", "fk_jacobian", "kernels"]
