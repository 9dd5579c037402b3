"""Laplace–Beltrami spectrum of a triangle mesh (paper Section 3).

Conventions (stated once, used everywhere in spectralpose):

* stiffness ``L = -igl.cotmatrix(V, F)``: symmetric positive semi-definite, ``L @ 1 = 0``;
* mass ``M = diag(m)``: libigl's lumped mixed-Voronoi mass (Meyer et al. 2003), ``m.sum()`` is
  the surface area;
* the generalized eigenproblem ``L φ = λ M φ`` (Eq. 5), eigenvalues ascending, ``λ_0 ≈ 0``;
* eigenvectors are M-orthonormal, ``Φᵀ M Φ = I`` (Eq. 9), with a canonical sign: the entry of
  largest magnitude is positive (ties: the lowest vertex index);
* vertex order is that of the input mesh.

The solver is a block Krylov–Schur (thick-restart block Lanczos) iteration on the shift-inverted
operator ``M^½ (L − σM)⁻¹ M^½`` with one sparse Cholesky factorization (cholespy/CHOLMOD, SuperLU
as a fallback) and BLAS-3 orthogonalization. ARPACK (``method="arpack"``) is kept as the reference.
"""

from __future__ import annotations

import json
import logging
import time
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.sparse.csgraph import connected_components

from .. import _igl
from .._arrays import readonly
from .._files import savez_atomic
from ..errors import ConvergenceError, InvalidMeshError, SpectrumWarning
from ..mesh.gate import Mesh
from .memory import check_spectrum_memory
from .parallel import RowSplit, spectrum_threads, workspace

__all__ = ["Factorization", "LaplaceOperator", "Spectrum", "laplace_spectrum"]

log = logging.getLogger(__name__)

Backend = Literal["auto", "cholespy", "superlu"]
Method = Literal["krylov-schur", "arpack"]

#: Relative residual ``‖Tφ − θφ‖ / θ`` at which a Ritz pair counts as converged: eigenvalues
#: then carry a relative error ~ tol² · k (far below 1e-12) and eigenvectors ~ tol · k.
DEFAULT_TOL = 1e-9

#: Eigenvalues below this multiple of ``4π / area`` (≈ λ_1 of a sphere of that area, the
#: smallest non-zero eigenvalue one expects for a connected surface) count as zero.
ZERO_EIGENVALUE_RTOL = 1e-6


def canonical_signs(vectors: np.ndarray) -> np.ndarray:
    """Signs (±1 per column) that make each column's largest-magnitude entry positive.

    Ties are broken by the lowest row index (``argmax`` returns the first maximum).
    """
    idx = np.argmax(np.abs(vectors), axis=0)
    s = np.sign(vectors[idx, np.arange(vectors.shape[1])])
    s[s == 0] = 1.0
    return s


@dataclass(frozen=True, eq=False)
class Spectrum:
    """The first k eigenpairs of ``L φ = λ M φ``.

    Attributes
    ----------
    eigenvalues : (k,) float64 ndarray
        Ascending; ``eigenvalues[0] ≈ 0``.
    eigenvectors : (n, k) float64 ndarray
        M-orthonormal columns (``Φᵀ M Φ = I``) with canonical signs.
    mass : (n,) float64 ndarray
        Lumped Voronoi mass (diagonal of M).
    area : float
        Surface area (``mass.sum()``).
    n_zero : int
        Number of eigenvalues counted as zero (one per connected component).
    info : dict
        Solver record: method, backend, shift, iterations, solves, timings.
    """

    eigenvalues: np.ndarray
    eigenvectors: np.ndarray
    mass: np.ndarray
    area: float
    n_zero: int = 1
    info: dict = field(default_factory=dict, repr=False)

    @property
    def k(self) -> int:
        return int(self.eigenvalues.shape[0])

    @property
    def n_vertices(self) -> int:
        return int(self.eigenvectors.shape[0])

    def truncated(self, k: int) -> Spectrum:
        """The first ``k`` eigenpairs (copies; same mass, area, kernel and solver record)."""
        if not 1 <= k <= self.k:
            raise ValueError(f"k: expected 1..{self.k} eigenpairs (got {k})")
        return replace(
            self,
            eigenvalues=self.eigenvalues[:k].copy(),
            eigenvectors=np.ascontiguousarray(self.eigenvectors[:, :k]),
        )

    def save(self, path: str | Path) -> Path:
        """Write to ``.npz`` (arrays) with the solver record as JSON inside; no pickle."""
        return savez_atomic(
            path,
            eigenvalues=self.eigenvalues,
            eigenvectors=self.eigenvectors,
            mass=self.mass,
            area=np.float64(self.area),
            n_zero=np.int64(self.n_zero),
            info=np.array(json.dumps(self.info, sort_keys=True)),
        )

    @classmethod
    def load(cls, path: str | Path) -> Spectrum:
        with np.load(Path(path), allow_pickle=False) as d:
            return cls(
                readonly(d["eigenvalues"]),
                readonly(d["eigenvectors"]),
                readonly(d["mass"]),
                float(d["area"]),
                int(d["n_zero"]),
                json.loads(str(d["info"])),
            )


class Factorization:
    """Sparse symmetric positive-definite factorization with a multi-right-hand-side solve."""

    def __init__(self, a: sp.csr_matrix, backend: Backend) -> None:
        self.backend = backend
        if backend in ("auto", "cholespy"):
            try:
                from cholespy import CholeskySolverD, MatrixType
            except ImportError:
                if backend == "cholespy":
                    raise
                backend = "superlu"
            else:
                # cholespy modifies CSC input in place: hand it its own CSR copy, int32 indices
                self._chol = CholeskySolverD(
                    a.shape[0],
                    a.indptr.astype(np.int32),
                    a.indices.astype(np.int32),
                    a.data.astype(np.float64),
                    MatrixType.CSR,
                )
                self.backend = "cholespy"
                return
        lu = spla.splu(
            a.tocsc(),
            permc_spec="MMD_AT_PLUS_A",
            diag_pivot_thresh=0.0,
            options={"SymmetricMode": True},
        )
        self._lu = lu
        self.backend = "superlu"

    def solve(self, b: np.ndarray) -> np.ndarray:
        b = np.ascontiguousarray(b, dtype=np.float64)
        if self.backend == "cholespy":
            x = np.empty_like(b)
            self._chol.solve(b, x)
            return x
        return self._lu.solve(b)


class LaplaceOperator:
    """Cotangent stiffness, Voronoi mass and a shift-inverted factorization of one mesh.

    Build it once and call :meth:`spectrum` for several ``k`` (the factorization is reused).

    Parameters
    ----------
    mesh : Mesh
    backend : {"auto", "cholespy", "superlu"}
        Sparse factorization; "auto" takes cholespy (CHOLMOD) and falls back to SuperLU.

    Attributes
    ----------
    stiffness : (n, n) scipy.sparse.csr_matrix, float64
        ``L = -cotmatrix``, symmetric PSD.
    mass : (n,) float64 ndarray
        Diagonal of the lumped Voronoi mass matrix.
    area : float
    sigma : float
        Shift of the factorized matrix ``L − σM`` (σ < 0 keeps it positive definite).
    """

    def __init__(self, mesh: Mesh, *, backend: Backend = "auto") -> None:
        if not isinstance(mesh, Mesh):
            raise TypeError(
                f"mesh: expected a spectralpose.Mesh (got {type(mesh).__name__}); "
                "build one with Mesh.from_arrays(vertices, faces) or load_mesh(path)"
            )
        topo = mesh.report.topology
        if topo is not None and topo.n_unreferenced_vertices:
            raise InvalidMeshError(
                f"mesh: {topo.n_unreferenced_vertices} vertices belong to no face and have zero "
                "mass, so L φ = λ M φ is singular; use mesh.largest_component().mesh"
            )
        self.mesh = mesh
        self.n_components = 1 if topo is None else topo.n_components
        t0 = time.perf_counter()
        self.stiffness = _igl.cotangent_stiffness(mesh.vertices, mesh.faces)
        self.mass = _igl.voronoi_mass(mesh.vertices, mesh.faces)
        if not np.all(self.mass > 0):
            raise InvalidMeshError(
                f"mesh: {int(np.count_nonzero(self.mass <= 0))} vertices have non-positive "
                "Voronoi area; remove degenerate triangles"
            )
        self.area = float(self.mass.sum())
        self.sigma = -0.01 * 4.0 * np.pi / self.area
        self._backend: Backend = backend
        self._factor: Factorization | None = None
        self.timings = {"assemble": time.perf_counter() - t0}

    @property
    def n_vertices(self) -> int:
        return int(self.mass.shape[0])

    @property
    def shifted(self) -> sp.csr_matrix:
        """``L − σM`` as CSR float64."""
        return (self.stiffness - self.sigma * sp.diags(self.mass)).tocsr()

    def _kernel_basis(self, sqrt_m: np.ndarray) -> np.ndarray:
        """Orthonormal basis (n, c) of the kernel of ``M^-½ L M^-½``: ``M^½ 1_c / √area_c``."""
        n_comp, label = connected_components(self.stiffness, directed=False)
        z = np.zeros((self.n_vertices, n_comp))
        z[np.arange(self.n_vertices), label] = sqrt_m
        z /= np.linalg.norm(z, axis=0)
        return z

    def _factorization(self) -> Factorization:
        if self._factor is None:
            t0 = time.perf_counter()
            self._factor = Factorization(self.shifted, self._backend)
            self.timings["factorize"] = time.perf_counter() - t0
        return self._factor

    def spectrum(
        self,
        k: int,
        *,
        method: Method = "krylov-schur",
        tol: float = DEFAULT_TOL,
        block_size: int | None = None,
        max_restarts: int = 200,
        blas_threads: int | None = 1,
        threads: int | None = None,
        memory_limit: int | None = None,
    ) -> Spectrum:
        """The k smallest eigenpairs of ``L φ = λ M φ``; see :func:`laplace_spectrum`.

        Before anything is allocated, the memory the solve needs is estimated
        (:func:`~spectralpose.spectral.memory.spectrum_memory`) and compared with
        ``memory_limit`` bytes (None: what the machine, the cgroup and ``ulimit -v`` leave this
        process); too much raises :class:`~spectralpose.errors.InsufficientMemoryError`, which
        says how much it needs and which k or mesh size would fit.

        ``threads`` splits the Krylov basis' dense products by rows over that many threads
        (None: :func:`~spectralpose.spectral.parallel.thread_budget`, i.e. the free cores,
        one inside a worker pool; never more than one thread per
        :data:`~spectralpose.spectral.parallel.MIN_ROWS_PER_THREAD` vertices). The sparse
        solves stay on one thread: cholespy holds the GIL in ``solve`` (measured).

        ``blas_threads`` caps the BLAS threads during the solve (None: leave them alone). The
        block operations here are narrow and memory-bound: on this 2-core machine two BLAS
        threads were never faster than one, and under load up to 40× slower (k = 40, 2.4k
        vertices: 2.0 s against 0.05 s), so the default is 1 — the row split above is how a
        spectrum uses several cores.
        """
        n_threads = spectrum_threads(self.n_vertices, threads)
        check_spectrum_memory(
            self.n_vertices,
            _check_k(k, self.n_vertices),
            memory_limit=memory_limit,
            method=method,
            block_size=block_size,
            factorized=self._factor is not None,
        )
        if blas_threads is None:
            return self._spectrum(k, method, tol, block_size, max_restarts, n_threads)
        from threadpoolctl import threadpool_limits

        with threadpool_limits(limits=int(blas_threads), user_api="blas"):
            return self._spectrum(k, method, tol, block_size, max_restarts, n_threads)

    def _spectrum(
        self,
        k: int,
        method: Method,
        tol: float,
        block_size: int | None,
        max_restarts: int,
        threads: int = 1,
    ) -> Spectrum:
        with RowSplit(self.n_vertices, threads) as rows:
            return self._spectrum_rows(k, method, tol, block_size, max_restarts, rows)

    def _spectrum_rows(
        self,
        k: int,
        method: Method,
        tol: float,
        block_size: int | None,
        max_restarts: int,
        rows: RowSplit,
    ) -> Spectrum:
        n = self.n_vertices
        k = _check_k(k, n)
        if not (0 < tol < 1e-2):
            raise ValueError(
                f"tol: must lie in (0, 1e-2) (got {tol}); the default is {DEFAULT_TOL}"
            )
        fac = self._factorization()
        t0 = time.perf_counter()
        sqrt_m = np.sqrt(self.mass)
        inv_sqrt_m = 1.0 / sqrt_m

        def apply_t(y: np.ndarray) -> np.ndarray:  # T = M^½ (L − σM)⁻¹ M^½
            return sqrt_m[:, None] * fac.solve(sqrt_m[:, None] * y)  # n × b: cheap, serial

        b = block_size or _default_block(k)
        if method == "krylov-schur" and (n <= DENSE_MAX_VERTICES or not _fits_krylov(n, k, b)):
            # small problems: a dense generalized eigensolve is exact and fast
            lam_d, x_d = sla.eigh(
                self.stiffness.toarray(), np.diag(self.mass), subset_by_index=[0, k - 1]
            )
            theta, y = 1.0 / (lam_d - self.sigma), sqrt_m[:, None] * x_d
            stats: dict[str, Any] = {"solves": 0, "restarts": 0, "dense": True}
        elif method == "krylov-schur":
            # Deflate the known kernel of L exactly: one constant per connected component.
            # Without it the huge θ_0 = 1/|σ| sets a rounding floor far above tol for the rest.
            z = self._kernel_basis(sqrt_m)
            nz = z.shape[1]

            def apply_deflated(y: np.ndarray) -> np.ndarray:
                w = apply_t(y)
                return w - z @ (z.T @ w)

            theta, y, stats = _block_krylov_schur(
                apply_deflated,
                n,
                k - nz,
                b=b,
                tol=tol,
                max_restarts=max_restarts,
                deflate=z,
                rows=rows,
            )
            theta = np.concatenate([np.full(nz, 1.0 / -self.sigma), theta])
            y_all = workspace((n, nz + y.shape[1]))  # np.hstack([z, y]), without huge pages
            y_all[:, :nz] = z
            y_all[:, nz:] = y
            y = y_all
            stats["deflated"] = nz
        elif method == "arpack":
            op = spla.LinearOperator((n, n), matvec=lambda x: apply_t(x[:, None])[:, 0])
            v0 = np.random.default_rng(0).standard_normal(n)
            try:
                theta, y = spla.eigsh(op, k=k, which="LA", v0=v0, tol=0.0)
            except spla.ArpackNoConvergence as exc:
                raise ConvergenceError(
                    f"k: ARPACK did not converge for k={k} ({len(exc.eigenvalues)} converged); "
                    "use method='krylov-schur' or a smaller k"
                ) from exc
            stats = {"solves": None, "restarts": None}
        else:
            raise ValueError(
                f"method: unknown solver {method!r}; use 'krylov-schur' (default) or 'arpack'"
            )
        x = np.multiply(inv_sqrt_m[:, None], y, out=workspace(y.shape))
        # Rayleigh quotients on the original pencil (xᵀMx = 1): for converged Ritz vectors the
        # error is the squared residual, below 1e-16 relative. (A full Rayleigh–Ritz here cost
        # 9% of the time at 100k vertices, k = 130, for no measurable gain.)
        nz = stats.get("deflated", 0)
        lam = np.einsum("ij,ij->j", x, self.stiffness @ x)
        lam[:nz] = 0.0  # deflated kernel vectors are exact
        order = np.argsort(lam, kind="stable")[:k]  # k < number of components: keep k
        lam, x = lam[order], np.take(x, order, axis=1, out=workspace((n, order.size)))
        x *= canonical_signs(x)
        elapsed = time.perf_counter() - t0
        zero_cut = ZERO_EIGENVALUE_RTOL * 4.0 * np.pi / self.area
        lam[np.abs(lam) < zero_cut] = 0.0  # round-off of a zero eigenvalue is not information
        n_zero = int(np.count_nonzero(lam == 0.0))
        if n_zero > 1:
            warnings.warn(
                f"mesh: {n_zero} zero eigenvalues (one per connected component: "
                f"{self.n_components} components); spectra of disconnected meshes mix the "
                "components: analyse mesh.largest_component().mesh instead",
                SpectrumWarning,
                stacklevel=4,
            )
        info = {
            "method": method,
            "backend": fac.backend,
            "sigma": self.sigma,
            "tol": tol,
            "k": k,
            "n_vertices": n,
            "threads": rows.threads,
            "timings": {**self.timings, "eigensolve": elapsed},
            **stats,
        }
        return Spectrum(
            readonly(lam),
            readonly(x),
            readonly(self.mass.copy()),
            self.area,
            n_zero,
            info,
        )


def _check_k(k: int, n: int) -> int:
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)):
        raise TypeError(f"k: expected an int (got {type(k).__name__})")
    k = int(k)
    if k < 1:
        raise ValueError(f"k: must be at least 1 (got {k})")
    if k >= n:
        raise ValueError(
            f"k: must be smaller than the number of vertices (got k={k}, n={n}); "
            "ask for fewer eigenpairs or use a finer mesh"
        )
    return k


#: Meshes up to this many vertices are solved densely (LAPACK), exactly and in well under 1 s.
DENSE_MAX_VERTICES = 1200


def _krylov_sizes(n: int, k: int, b: int) -> tuple[int, int]:
    """Maximum basis size and number of Ritz vectors kept at a restart."""
    m_max = int(min(n - 1, max(int(2.5 * k) + 2 * b, k + 10 * b)))
    m_max -= m_max % b
    keep = min(k + max(b, int(0.3 * k)), m_max - 2 * b)
    return m_max, keep


def _fits_krylov(n: int, k: int, b: int) -> bool:
    return _krylov_sizes(n, k, b)[1] >= k


def _default_block(k: int) -> int:
    """Block size ≈ k/8 clipped to [4, 8] (2 below k = 16).

    Measured at 111k vertices, k = 130: b = 8 needs 480 solves, b = 16 736, b = 24 888; a
    multi-RHS CHOLMOD solve costs ~4.3 ms per right-hand side at b = 8 against 10.7 ms alone,
    and every block step streams the whole basis through memory, so b = 8 is the sweet spot.
    Below k = 16, b = 2 (k = 10 at 28k vertices: 44 solves and 96 ms against 80 and 192 ms
    with b = 4): few wanted pairs gain more from a long Krylov sequence than from blocking.
    """
    if k < 16:
        return 2
    return int(np.clip(k // 8, 4, 8))


def _cholesky_factor(g: np.ndarray) -> np.ndarray | None:
    """Upper Cholesky factor ``r`` of a Gram matrix ``g = rᵀr``; None when ``g`` is not
    positive definite or too ill-conditioned for Cholesky-QR to keep orthogonality."""
    try:
        r = np.linalg.cholesky(g).T
    except np.linalg.LinAlgError:
        return None
    if np.min(np.abs(np.diag(r))) < 1e-7 * np.max(np.abs(np.diag(r))):
        return None
    return r


def _orthonormalize(
    w: np.ndarray,
    q: np.ndarray,
    rng: np.random.Generator,
    rows: RowSplit,
    local: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Orthogonalize ``w`` against the orthonormal ``q`` (one block classical Gram–Schmidt pass
    after the caller's local three-term step), then orthonormalize it (Cholesky-QR2).

    ``local = (qb, d)``: the last part of that local step, ``w -= qb @ d``, done here in the
    same pass over the rows as the Gram–Schmidt coefficients. ``w`` is updated in place.
    Every pass is one :meth:`RowSplit.reduce` (one hand-off to the threads per pass).

    Returns the coefficients ``c = qᵀ w``, the new orthonormal block and its triangular factor.
    Rank-deficient directions are replaced by random ones (orthogonalized too) with zero coupling.
    """

    def coefficients(s: slice) -> np.ndarray:
        if local is not None:
            w[s] -= local[0][s] @ local[1]
        return q[s].T @ w[s]

    c = rows.reduce(coefficients)

    def gram(s: slice) -> np.ndarray:
        w[s] -= q[s] @ c
        return w[s].T @ w[s]

    r1 = _cholesky_factor(rows.reduce(gram))
    if r1 is not None:
        rinv1 = sla.solve_triangular(r1, np.eye(r1.shape[0]))
        w1 = np.empty(w.shape)  # C order, as `w @ rinv1` gives (see RowSplit.mul)

        def second(s: slice) -> np.ndarray:
            np.matmul(w[s], rinv1, out=w1[s])
            return w1[s].T @ w1[s]

        r2 = _cholesky_factor(rows.reduce(second))
        if r2 is not None:
            rinv2 = sla.solve_triangular(r2, np.eye(r2.shape[0]))
            qn = rows.mul(w1, rinv2)
            # re-orthogonalize the (already tiny) leak back into q once more, cheaply
            return c, qn, r2 @ r1
    # rank-deficient block: Householder QR with random replacement directions
    c2 = q.T @ w
    w -= q @ c2
    c += c2
    qn, r = np.linalg.qr(w)
    scale = np.abs(np.diag(r))
    small = scale < 1e-10 * max(1e-300, float(scale.max(initial=0.0)))
    if np.any(small):
        z = rng.standard_normal((w.shape[0], int(small.sum())))
        basis = np.hstack([q, qn[:, ~small]])
        for _ in range(2):
            z -= basis @ (basis.T @ z)
        zq, _ = np.linalg.qr(z)
        qn = qn.copy()
        qn[:, small] = zq
        r = r.copy()
        r[small, :] = 0.0
    return c, qn, r


def _block_krylov_schur(
    apply_t,
    n: int,
    k: int,
    *,
    b: int,
    tol: float,
    max_restarts: int,
    deflate: np.ndarray,
    rows: RowSplit | None = None,
) -> tuple[np.ndarray, np.ndarray, dict]:
    """Largest k eigenpairs of the symmetric positive operator ``apply_t`` on the orthogonal
    complement of the orthonormal columns of ``deflate``.

    Thick-restart block Lanczos with full reorthogonalization: the basis grows by blocks of b
    vectors up to ``m_max``; then the Ritz vectors of the ``keep`` largest values (plus the
    residual block) are kept and the projected matrix becomes diagonal with one coupling row.
    """
    if rows is None:
        rows = RowSplit(n, 1)
    rng = np.random.default_rng(20130101)
    m_max, keep = _krylov_sizes(n, k, b)
    q = workspace((n, m_max + b), order="F")  # column blocks contiguous
    h = np.zeros((m_max + b, m_max + b))
    if k <= 0:
        return np.empty(0), np.empty((n, 0)), {"solves": 0, "restarts": 0}
    v0 = rng.standard_normal((n, b))
    for _ in range(2):
        v0 -= deflate @ (deflate.T @ v0)
    q[:, :b], _ = np.linalg.qr(v0)
    m = 0  # columns of q[:, :m] are the basis; q[:, m:m+b] is the next block
    local_start = 0  # first column whose coupling to the next block is non-zero
    solves = 0
    restarts = 0
    theta = np.empty(0)
    s = np.empty((0, 0))

    def ritz() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        hm = h[:m, :m]
        th, sv = np.linalg.eigh(0.5 * (hm + hm.T))
        th, sv = th[::-1], sv[:, ::-1]
        cpl = h[m : m + b, :m]  # residual block's coupling to the basis
        res = np.linalg.norm(cpl @ sv[:, :k], axis=0)
        return th, sv, cpl, res <= tol * np.abs(th[:k])

    # check convergence every ~32 new vectors once the basis can hold the wanted pairs, so a
    # run stops as soon as it converges instead of filling the basis first
    check_every = max(1, 32 // b)
    while True:
        done = False
        steps = 0
        while m + b <= m_max:
            blk = slice(m, m + b)
            w = apply_t(q[:, blk])
            solves += b
            # local step: the couplings to earlier blocks are known (symmetry of h)
            lo = local_start
            known = h[lo:m, blk]
            q_local = q[:, lo:m] if m > lo else None
            q_blk = q[:, blk]

            def local_step(s: slice, w=w, q_local=q_local, known=known, q_blk=q_blk) -> np.ndarray:
                if q_local is not None:
                    w[s] -= q_local[s] @ known
                return q_blk[s].T @ w[s]

            diag = rows.reduce(local_step)
            c, qn, r = _orthonormalize(w, q[:, : m + b], rng, rows, local=(q_blk, diag))
            c[lo:m] += known
            c[m : m + b] += diag
            local_start = m
            h[: m + b, blk] = c
            h[blk, : m + b] = c.T
            q[:, m + b : m + 2 * b] = qn
            h[m + b : m + 2 * b, blk] = r
            h[blk, m + b : m + 2 * b] = r.T
            m += b
            steps += 1
            if m >= keep + 2 * b and m + b <= m_max and steps % check_every == 0:
                theta, s, coupling, converged = ritz()
                if np.all(converged):
                    done = True
                    break
        if not done:
            theta, s, coupling, converged = ritz()
        log.debug("restart %d: %d/%d converged", restarts, int(converged.sum()), k)
        if np.all(converged):
            break
        if restarts >= max_restarts:
            raise ConvergenceError(
                f"k: block Krylov–Schur did not converge ({int(converged.sum())} of {k} "
                f"eigenpairs after {restarts} restarts, {solves} solves); raise max_restarts, "
                "loosen tol, or try method='arpack'"
            )
        restarts += 1
        # thick restart: keep the `keep` largest Ritz vectors and the residual block
        sk = s[:, :keep]
        rows.mul(q[:, :m], sk, out=q[:, :keep])  # via a C-ordered temporary
        q[:, keep : keep + b] = q[:, m : m + b]
        cpl = coupling @ sk
        h[:] = 0.0
        h[np.arange(keep), np.arange(keep)] = theta[:keep]
        h[keep : keep + b, :keep] = cpl
        h[:keep, keep : keep + b] = cpl.T
        m = keep  # the residual block q[:, keep:keep+b] is expanded next
        local_start = 0
    y = rows.mul(q[:, :m], s[:, :k])
    return theta[:k], y, {"solves": solves, "restarts": restarts, "basis": m_max, "block": b}


def laplace_spectrum(
    mesh: Mesh,
    k: int,
    *,
    method: Method = "krylov-schur",
    backend: Backend = "auto",
    tol: float = DEFAULT_TOL,
    threads: int | None = None,
    memory_limit: int | None = None,
) -> Spectrum:
    """The k smallest eigenpairs of the cotangent Laplace–Beltrami operator (Eq. 5).

    Parameters
    ----------
    mesh : Mesh
    k : int
        Number of eigenpairs, ``1 <= k < n``; ``λ_0 ≈ 0`` is included.
    method : {"krylov-schur", "arpack"}
        Block Krylov–Schur (default, fast at large k) or scipy's ARPACK (reference).
    backend : {"auto", "cholespy", "superlu"}
    tol : float
        Relative residual for convergence (see :data:`DEFAULT_TOL`).
    threads : int, optional
        Threads for the dense products (None: the free cores, one inside a worker pool; see
        :mod:`spectralpose.spectral.parallel`). The eigenpairs agree to rounding whatever the
        count.
    memory_limit : int, optional
        Bytes the solve may take (None: what this process may still allocate).

    Returns
    -------
    Spectrum

    Raises
    ------
    ValueError
        ``k`` out of range.
    ConvergenceError
        The iteration did not converge.
    InsufficientMemoryError
        Refused up front: the estimated memory exceeds ``memory_limit`` / what is available.

    Warns
    -----
    SpectrumWarning
        Several zero eigenvalues (a mesh with several components).
    """
    return LaplaceOperator(mesh, backend=backend).spectrum(
        k, method=method, tol=tol, threads=threads, memory_limit=memory_limit
    )
