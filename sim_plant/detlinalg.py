"""Small dense linear algebra with the same bits on every CPU (lists of floats).

The arms' constant matrices (structural damping, the partition of B) were computed with
numpy/scipy, i.e. OpenBLAS and LAPACK, whose kernels are chosen per processor (a
Haswell, Zen or generic-SSE kernel sums in other orders): the constants, and so every
trajectory, differed in the last bits between CPUs. These few routines, for the sizes
the models have (<= 12), use IEEE +, -, *, /, sqrt only and math.fsum (correctly
rounded, hence independent of the order) for inner products.
"""
import math


def dot(a, b):
    """Correctly rounded inner product of two sequences."""
    return math.fsum([float(u) * float(v) for u, v in zip(a, b)])


def matmul(a, b):
    """a @ b for lists of rows."""
    bt = list(zip(*b))
    return [[dot(row, col) for col in bt] for row in a]


def cholesky(a):
    """Lower-triangular L with L L^T = a (a symmetric positive definite, list of rows)."""
    n = len(a)
    L = [[0.0] * n for _ in range(n)]
    for i in range(n):
        for j in range(i + 1):
            s = float(a[i][j]) - dot(L[i][:j], L[j][:j])
            if i == j:
                if not s > 0.0:
                    raise ValueError("matrix is not positive definite")
                L[i][i] = math.sqrt(s)
            else:
                L[i][j] = s / L[j][j]
    return L


def solve_lower(L, b):
    """x with L x = b (forward substitution)."""
    x = []
    for i in range(len(L)):
        x.append((float(b[i]) - dot(L[i][:i], x)) / L[i][i])
    return x


def solve_upper_t(L, b):
    """x with L^T x = b (back substitution with the transpose of a lower L)."""
    n = len(L)
    x = [0.0] * n
    for i in range(n - 1, -1, -1):
        x[i] = (float(b[i]) - dot([L[k][i] for k in range(i + 1, n)], x[i + 1:])) / L[i][i]
    return x


def spd_inverse(a):
    """Inverse of a symmetric positive definite matrix (Cholesky), symmetrised."""
    L = cholesky(a)
    n = len(a)
    cols = []
    for j in range(n):
        e = [1.0 if i == j else 0.0 for i in range(n)]
        cols.append(solve_upper_t(L, solve_lower(L, e)))
    inv = [[cols[j][i] for j in range(n)] for i in range(n)]
    return [[0.5 * (inv[i][j] + inv[j][i]) for j in range(n)] for i in range(n)]


def sym_eig(a, sweeps=100):
    """Eigenvalues (ascending) and eigenvectors (columns, orthonormal) of a symmetric
    matrix by cyclic Jacobi rotations (a deterministic sequence of IEEE operations)."""
    n = len(a)
    A = [[float(a[i][j]) for j in range(n)] for i in range(n)]
    V = [[1.0 if i == j else 0.0 for j in range(n)] for i in range(n)]
    for _ in range(sweeps):
        off = math.fsum([A[i][j] * A[i][j] for i in range(n) for j in range(n) if i != j])
        scale = math.fsum([A[i][i] * A[i][i] for i in range(n)])
        if off <= 1e-34 * scale:
            break
        for p in range(n - 1):
            for q in range(p + 1, n):
                apq = A[p][q]
                if apq == 0.0:
                    continue
                theta = (A[q][q] - A[p][p]) / (2.0 * apq)
                t = (1.0 if theta >= 0.0 else -1.0) / (abs(theta) + math.sqrt(theta * theta + 1.0))
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for k in range(n):   # A <- A J (columns p, q)
                    akp, akq = A[k][p], A[k][q]
                    A[k][p] = c * akp - s * akq
                    A[k][q] = s * akp + c * akq
                for k in range(n):   # A <- J^T A (rows p, q)
                    apk, aqk = A[p][k], A[q][k]
                    A[p][k] = c * apk - s * aqk
                    A[q][k] = s * apk + c * aqk
                A[p][q] = A[q][p] = 0.0
                for k in range(n):
                    vkp, vkq = V[k][p], V[k][q]
                    V[k][p] = c * vkp - s * vkq
                    V[k][q] = s * vkp + c * vkq
    order = sorted(range(n), key=lambda i: A[i][i])
    vals = [A[i][i] for i in order]
    vecs = [[V[k][i] for i in order] for k in range(n)]
    return vals, vecs
