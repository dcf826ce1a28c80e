/*
 * _care.c - small dense continuous algebraic Riccati equation (CARE) kernel.
 *
 *     A^T P + P A - P B Rinv B^T P + Q = 0,        K = Rinv B^T P
 *
 * for n <= NK_MAX_N states and m <= NK_MAX_M inputs, solved by warm-started
 * Newton-Kleinman iteration.  Plain CPython C API + buffer protocol (no numpy
 * C API, so the module builds without numpy headers).  All work arrays live on
 * the stack: no malloc in the hot path, and the GIL is deliberately kept (the
 * call takes a few microseconds; releasing it could hand the interpreter to
 * another thread for a whole switch interval).
 *
 * Python signature
 * ----------------
 *     nk_solve(A, B, Q, Rinv, P, max_iter=8, tol=1e-12, K=None)
 *         -> (status: int, iterations: int, residual: float)
 *
 * A (n,n), B (n,m), Q (n,n), Rinv (m,m), P (n,n, writable) and the optional
 * K (m,n, writable) must be C-contiguous float64 buffers (numpy arrays).
 * Wrong type / dtype -> TypeError; wrong shape, non-contiguous, read-only or
 * non-finite input -> ValueError.  Q and Rinv are taken as symmetric (only
 * their upper triangles are used where it matters); P's entry value is
 * symmetrised.
 *
 * P is in/out: on entry the warm start (a previous stabilising solution), on
 * exit the solution -- but P (and K) are written ONLY when status == 0; on any
 * failure they are left exactly as they were on entry.
 *
 * Status codes
 *     0 NK_OK             converged, certified (see below)
 *     1 NK_NOT_STABILISING an iterate X failed the Cholesky test, i.e. the
 *                          corresponding A - B K is not Hurwitz (bad warm start)
 *     2 NK_SINGULAR       the Lyapunov linear system was (numerically) singular
 *                          (A - B K has eigenvalues with lambda_i + lambda_j ~ 0)
 *     3 NK_NO_CONVERGENCE max_iter iterations without meeting tol
 * residual is the relative Riccati residual of the P that is returned on
 * status 0 (of the entry P otherwise):
 *     ||A^T P + P A - P B Rinv B^T P + Q||_max / max(1, ||Q||_max).
 *
 * Algorithm (Newton-Kleinman)
 * ---------------------------
 *     K_k   = Rinv B^T P_k,  A_k = A - B K_k,
 *     W_k   = Q + K_k^T R K_k = Q + (B^T P_k)^T Rinv (B^T P_k)   (R = Rinv^-1
 *             is never formed),
 *     solve A_k^T X + X A_k = -W_k for symmetric X (the n(n+1)/2 unknowns of
 *     the upper triangle, Gaussian elimination with partial pivoting),
 *     stop when ||X - P_k||_max <= tol * max(1, ||X||_max), P_{k+1} = X.
 *
 * Certification instead of eig
 * ----------------------------
 * With Q positive definite, W_k = Q + K_k^T R K_k is positive definite, so by
 * Lyapunov's theorem the (unique) solution X of A_k^T X + X A_k = -W_k is
 * positive definite iff A_k is Hurwitz.  Every iterate is therefore checked
 * with a Cholesky factorisation; failure means the warm start (or an iterate)
 * was not stabilising and we return status 1 instead of possibly converging to
 * a non-stabilising solution of the ARE.  At the converged P the ARE can be
 * rewritten as (A - B K)^T P + P (A - B K) = -(Q + K^T R K) + E, E = the
 * residual matrix, so P > 0 (Cholesky) plus a residual that is small against
 * lambda_min(Q) certifies that A - B K is Hurwitz without any eigenvalue
 * computation.  (The caller compares the returned residual with its bound.)
 * This is a floating-point certificate, not interval arithmetic.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <float.h>
#include <math.h>
#include <string.h>

#define NK_MAX_N 8
#define NK_MAX_M 8
#define NK_MAX_U (NK_MAX_N * (NK_MAX_N + 1) / 2)

#define NK_OK 0
#define NK_NOT_STABILISING 1
#define NK_SINGULAR 2
#define NK_NO_CONVERGENCE 3

/* Matrices are stored row-major with a fixed row stride S. */
#define S NK_MAX_N
#define IX(i, j) ((i) * S + (j))

typedef struct {
    int n, m;
    double A[S * S], B[S * S], Q[S * S], Rinv[S * S], P[S * S];
    double Kout[S * S];
} nk_problem;

/* ------------------------------------------------------------------ linear algebra */

static double max_abs(const double *X, int rows, int cols)
{
    double mx = 0.0;
    for (int i = 0; i < rows; i++)
        for (int j = 0; j < cols; j++) {
            double v = fabs(X[IX(i, j)]);
            if (v > mx)
                mx = v;
        }
    return mx;
}

/* G = B^T P (m x n), K = Rinv G (m x n). */
static void gain(const nk_problem *pr, const double *P, double *G, double *K)
{
    const int n = pr->n, m = pr->m;
    for (int i = 0; i < m; i++)
        for (int j = 0; j < n; j++) {
            double s = 0.0;
            for (int l = 0; l < n; l++)
                s += pr->B[IX(l, i)] * P[IX(l, j)];
            G[IX(i, j)] = s;
        }
    for (int i = 0; i < m; i++)
        for (int j = 0; j < n; j++) {
            double s = 0.0;
            for (int l = 0; l < m; l++)
                s += pr->Rinv[IX(i, l)] * G[IX(l, j)];
            K[IX(i, j)] = s;
        }
}

/* Cholesky test: 1 if the symmetric X (upper triangle used) is positive definite. */
static int is_pos_def(const double *X, int n)
{
    double L[S * S];
    for (int j = 0; j < n; j++) {
        double d = X[IX(j, j)];
        for (int k = 0; k < j; k++)
            d -= L[IX(j, k)] * L[IX(j, k)];
        if (!(d > 0.0) || !isfinite(d)) /* also rejects NaN */
            return 0;
        d = sqrt(d);
        L[IX(j, j)] = d;
        for (int i = j + 1; i < n; i++) {
            double s = X[IX(j, i)];
            for (int k = 0; k < j; k++)
                s -= L[IX(i, k)] * L[IX(j, k)];
            L[IX(i, j)] = s / d;
        }
    }
    return 1;
}

/*
 * Solve Ak^T X + X Ak = -W for symmetric X.  Unknowns: X[p][q], p <= q, numbered
 * row-major over the upper triangle.  Equation (i, j), i <= j:
 *     sum_l Ak[l][i] X[l][j] + sum_l X[i][l] Ak[l][j] = -W[i][j].
 * Gaussian elimination with partial pivoting.  Returns 0 or NK_SINGULAR.
 */
static int lyap_solve(int n, const double *Ak, const double *W, double *X)
{
    double M[NK_MAX_U][NK_MAX_U];
    double rhs[NK_MAX_U], sol[NK_MAX_U];
    int id[S][S];
    const int N = n * (n + 1) / 2;

    for (int i = 0, r = 0; i < n; i++)
        for (int j = i; j < n; j++, r++)
            id[i][j] = id[j][i] = r;
    for (int r = 0; r < N; r++)
        memset(M[r], 0, (size_t)N * sizeof(double));

    for (int i = 0; i < n; i++)
        for (int j = i; j < n; j++) {
            const int r = id[i][j];
            for (int l = 0; l < n; l++) {
                M[r][id[l][j]] += Ak[IX(l, i)];
                M[r][id[i][l]] += Ak[IX(l, j)];
            }
            rhs[r] = -W[IX(i, j)];
        }

    double scale = 0.0;
    for (int r = 0; r < N; r++)
        for (int c = 0; c < N; c++) {
            double v = fabs(M[r][c]);
            if (v > scale)
                scale = v;
        }
    if (!(scale > 0.0) || !isfinite(scale))
        return NK_SINGULAR;
    const double thresh = scale * (double)N * DBL_EPSILON;

    for (int c = 0; c < N; c++) {
        int p = c;
        double best = fabs(M[c][c]);
        for (int r = c + 1; r < N; r++) {
            double v = fabs(M[r][c]);
            if (v > best) {
                best = v;
                p = r;
            }
        }
        if (!(best > thresh))
            return NK_SINGULAR;
        if (p != c) {
            for (int k = c; k < N; k++) {
                double t = M[c][k];
                M[c][k] = M[p][k];
                M[p][k] = t;
            }
            double t = rhs[c];
            rhs[c] = rhs[p];
            rhs[p] = t;
        }
        const double inv = 1.0 / M[c][c];
        for (int r = c + 1; r < N; r++) {
            const double f = M[r][c] * inv;
            if (f == 0.0)
                continue;
            for (int k = c + 1; k < N; k++)
                M[r][k] -= f * M[c][k];
            rhs[r] -= f * rhs[c];
        }
    }
    for (int r = N - 1; r >= 0; r--) {
        double s = rhs[r];
        for (int k = r + 1; k < N; k++)
            s -= M[r][k] * sol[k];
        sol[r] = s / M[r][r];
        if (!isfinite(sol[r]))
            return NK_SINGULAR;
    }
    for (int i = 0; i < n; i++)
        for (int j = i; j < n; j++)
            X[IX(i, j)] = X[IX(j, i)] = sol[id[i][j]];
    return 0;
}

/* Relative Riccati residual of P. */
static double riccati_residual(const nk_problem *pr, const double *P)
{
    const int n = pr->n, m = pr->m;
    double G[S * S], K[S * S];
    gain(pr, P, G, K);
    double mx = 0.0;
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++) {
            double s = pr->Q[IX(i, j)];
            for (int l = 0; l < n; l++)
                s += pr->A[IX(l, i)] * P[IX(l, j)] + P[IX(i, l)] * pr->A[IX(l, j)];
            for (int l = 0; l < m; l++)
                s -= G[IX(l, i)] * K[IX(l, j)];
            s = fabs(s);
            if (s > mx || !isfinite(s))
                mx = s;
        }
    double qn = max_abs(pr->Q, n, n);
    return mx / (qn > 1.0 ? qn : 1.0);
}

/* Newton-Kleinman from pr->P; on status 0 pr->P holds the solution. */
static int nk_iterate(nk_problem *pr, int max_iter, double tol, int *iterations)
{
    const int n = pr->n, m = pr->m;
    double P[S * S], X[S * S], G[S * S], K[S * S], Ak[S * S], W[S * S];
    memcpy(P, pr->P, sizeof(P));
    *iterations = 0;

    for (int it = 1; it <= max_iter; it++) {
        *iterations = it;
        gain(pr, P, G, K);
        for (int i = 0; i < n; i++)
            for (int j = 0; j < n; j++) {
                double s = pr->A[IX(i, j)];
                for (int l = 0; l < m; l++)
                    s -= pr->B[IX(i, l)] * K[IX(l, j)];
                Ak[IX(i, j)] = s;
            }
        /* W = Q + G^T Rinv G = Q + G^T K  (upper triangle is all lyap_solve reads) */
        for (int i = 0; i < n; i++)
            for (int j = i; j < n; j++) {
                double s = pr->Q[IX(i, j)];
                for (int l = 0; l < m; l++)
                    s += G[IX(l, i)] * K[IX(l, j)];
                W[IX(i, j)] = s;
            }
        if (lyap_solve(n, Ak, W, X) != 0)
            return NK_SINGULAR;
        if (!is_pos_def(X, n))
            return NK_NOT_STABILISING;

        double diff = 0.0, xn = 0.0;
        for (int i = 0; i < n; i++)
            for (int j = i; j < n; j++) {
                double d = fabs(X[IX(i, j)] - P[IX(i, j)]);
                double v = fabs(X[IX(i, j)]);
                if (d > diff)
                    diff = d;
                if (v > xn)
                    xn = v;
            }
        memcpy(P, X, sizeof(P));
        if (diff <= tol * (xn > 1.0 ? xn : 1.0)) {
            memcpy(pr->P, P, sizeof(P));
            return NK_OK;
        }
    }
    return NK_NO_CONVERGENCE;
}

/* ------------------------------------------------------------------ argument handling */

static int format_is_float64(const char *fmt)
{
    if (fmt == NULL) /* NULL format means unsigned bytes per the buffer protocol */
        return 0;
    if (*fmt == '@' || *fmt == '=')
        fmt++;
    else if (*fmt == '<' || *fmt == '>' || *fmt == '!') {
        const int little = (*fmt == '<');
        const unsigned one = 1;
        const int host_little = *(const unsigned char *)&one == 1;
        if (little != host_little)
            return 0;
        fmt++;
    }
    return fmt[0] == 'd' && fmt[1] == '\0';
}

/*
 * Acquire a C-contiguous 2-D float64 buffer.  rows/cols < 0 mean "any, 1..max".
 * On success view->obj is set and the caller must PyBuffer_Release it.
 */
static int get_matrix(PyObject *obj, Py_buffer *view, const char *name, int writable,
                      Py_ssize_t rows, Py_ssize_t cols, Py_ssize_t max_rows, Py_ssize_t max_cols)
{
    view->obj = NULL;
    if (!PyObject_CheckBuffer(obj)) {
        PyErr_Format(PyExc_TypeError, "%s must be a float64 numpy array (buffer protocol), got %.100s",
                     name, Py_TYPE(obj)->tp_name);
        return -1;
    }
    /* First a permissive request so that dtype and contiguity errors get clear messages. */
    if (PyObject_GetBuffer(obj, view, PyBUF_RECORDS_RO) != 0) {
        view->obj = NULL;
        PyErr_Clear();
        PyErr_Format(PyExc_TypeError, "%s: cannot read its buffer", name);
        return -1;
    }
    if (!format_is_float64(view->format) || view->itemsize != 8) {
        PyErr_Format(PyExc_TypeError, "%s must have dtype float64 (buffer format 'd'), got format '%s'",
                     name, view->format ? view->format : "B");
        goto fail;
    }
    if (view->ndim != 2) {
        PyErr_Format(PyExc_ValueError, "%s must be 2-D, got ndim=%d", name, view->ndim);
        goto fail;
    }
    if (!PyBuffer_IsContiguous(view, 'C')) {
        PyErr_Format(PyExc_ValueError, "%s must be C-contiguous", name);
        goto fail;
    }
    if (writable && view->readonly) {
        PyErr_Format(PyExc_ValueError, "%s must be writable", name);
        goto fail;
    }
    const Py_ssize_t r = view->shape[0], c = view->shape[1];
    if (r < 1 || c < 1 || r > max_rows || c > max_cols) {
        PyErr_Format(PyExc_ValueError, "%s has shape (%zd, %zd); supported sizes are 1..%zd x 1..%zd",
                     name, r, c, max_rows, max_cols);
        goto fail;
    }
    if ((rows >= 0 && r != rows) || (cols >= 0 && c != cols)) {
        PyErr_Format(PyExc_ValueError, "%s has shape (%zd, %zd), expected (%zd, %zd)", name, r, c,
                     rows >= 0 ? rows : r, cols >= 0 ? cols : c);
        goto fail;
    }
    return 0;
fail:
    PyBuffer_Release(view);
    view->obj = NULL;
    return -1;
}

/* Copy a contiguous rows x cols buffer into a stride-S matrix; -1 (ValueError) if non-finite. */
static int load(double *dst, const Py_buffer *view, const char *name)
{
    const Py_ssize_t rows = view->shape[0], cols = view->shape[1];
    const double *src = (const double *)view->buf;
    for (Py_ssize_t i = 0; i < rows; i++)
        for (Py_ssize_t j = 0; j < cols; j++) {
            double v = src[i * cols + j];
            if (!isfinite(v)) {
                PyErr_Format(PyExc_ValueError, "%s contains a non-finite value", name);
                return -1;
            }
            dst[IX(i, j)] = v;
        }
    return 0;
}

static PyObject *py_nk_solve(PyObject *self, PyObject *args, PyObject *kwargs)
{
    static char *kwlist[] = {"A", "B", "Q", "Rinv", "P", "max_iter", "tol", "K", NULL};
    PyObject *oA, *oB, *oQ, *oR, *oP, *oK = Py_None;
    int max_iter = 8;
    double tol = 1e-12;
    (void)self;
    if (!PyArg_ParseTupleAndKeywords(args, kwargs, "OOOOO|idO:nk_solve", kwlist, &oA, &oB, &oQ, &oR, &oP,
                                     &max_iter, &tol, &oK))
        return NULL;
    if (max_iter < 1) {
        PyErr_SetString(PyExc_ValueError, "max_iter must be >= 1");
        return NULL;
    }
    if (!(tol >= 0.0) || !isfinite(tol)) {
        PyErr_SetString(PyExc_ValueError, "tol must be finite and >= 0");
        return NULL;
    }

    Py_buffer vA, vB, vQ, vR, vP, vK;
    vA.obj = vB.obj = vQ.obj = vR.obj = vP.obj = vK.obj = NULL;
    PyObject *result = NULL;
    nk_problem pr;

    if (get_matrix(oA, &vA, "A", 0, -1, -1, NK_MAX_N, NK_MAX_N) != 0)
        goto done;
    const Py_ssize_t n = vA.shape[0];
    if (vA.shape[1] != n) {
        PyErr_Format(PyExc_ValueError, "A must be square, got shape (%zd, %zd)", n, vA.shape[1]);
        goto done;
    }
    if (get_matrix(oB, &vB, "B", 0, n, -1, NK_MAX_N, NK_MAX_M) != 0)
        goto done;
    const Py_ssize_t m = vB.shape[1];
    if (get_matrix(oQ, &vQ, "Q", 0, n, n, NK_MAX_N, NK_MAX_N) != 0)
        goto done;
    if (get_matrix(oR, &vR, "Rinv", 0, m, m, NK_MAX_M, NK_MAX_M) != 0)
        goto done;
    if (get_matrix(oP, &vP, "P", 1, n, n, NK_MAX_N, NK_MAX_N) != 0)
        goto done;
    if (oK != Py_None && get_matrix(oK, &vK, "K", 1, m, n, NK_MAX_M, NK_MAX_N) != 0)
        goto done;

    memset(&pr, 0, sizeof(pr));
    pr.n = (int)n;
    pr.m = (int)m;
    /* Inputs are copied first, so aliasing between arguments is harmless. */
    if (load(pr.A, &vA, "A") || load(pr.B, &vB, "B") || load(pr.Q, &vQ, "Q") || load(pr.Rinv, &vR, "Rinv") ||
        load(pr.P, &vP, "P"))
        goto done;
    for (int i = 0; i < pr.n; i++)
        for (int j = i + 1; j < pr.n; j++)
            pr.P[IX(i, j)] = pr.P[IX(j, i)] = 0.5 * (pr.P[IX(i, j)] + pr.P[IX(j, i)]);

    int iterations = 0;
    const int status = nk_iterate(&pr, max_iter, tol, &iterations);
    const double residual = riccati_residual(&pr, pr.P);

    if (status == NK_OK) {
        double *dst = (double *)vP.buf;
        for (int i = 0; i < pr.n; i++)
            for (int j = 0; j < pr.n; j++)
                dst[i * pr.n + j] = pr.P[IX(i, j)];
        if (vK.obj != NULL) {
            double G[S * S], K[S * S];
            gain(&pr, pr.P, G, K);
            double *kd = (double *)vK.buf;
            for (int i = 0; i < pr.m; i++)
                for (int j = 0; j < pr.n; j++)
                    kd[i * pr.n + j] = K[IX(i, j)];
        }
    }
    result = Py_BuildValue("(iid)", status, iterations, residual);

done:
    if (vA.obj) PyBuffer_Release(&vA);
    if (vB.obj) PyBuffer_Release(&vB);
    if (vQ.obj) PyBuffer_Release(&vQ);
    if (vR.obj) PyBuffer_Release(&vR);
    if (vP.obj) PyBuffer_Release(&vP);
    if (vK.obj) PyBuffer_Release(&vK);
    return result;
}

PyDoc_STRVAR(nk_solve_doc,
"nk_solve(A, B, Q, Rinv, P, max_iter=8, tol=1e-12, K=None) -> (status, iterations, residual)\n"
"\n"
"Warm-started Newton-Kleinman solve of A^T P + P A - P B Rinv B^T P + Q = 0.\n"
"All arrays: C-contiguous float64, A/Q/P (n,n), B (n,m), Rinv (m,m), n,m <= 8.\n"
"P (in/out) is the warm start; it is overwritten with the solution only when\n"
"status == 0.  If K (m,n) is given it receives Rinv B^T P on status 0.\n"
"status: 0 converged+certified (every iterate passed a Cholesky test),\n"
"1 not stabilising (an iterate was not positive definite), 2 singular\n"
"Lyapunov system, 3 no convergence within max_iter.\n"
"residual: ||A^T P + P A - P B Rinv B^T P + Q||_max / max(1, ||Q||_max).");

static PyMethodDef care_methods[] = {
    {"nk_solve", (PyCFunction)(void (*)(void))py_nk_solve, METH_VARARGS | METH_KEYWORDS, nk_solve_doc},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef care_module = {
    PyModuleDef_HEAD_INIT, "_care",
    "Small dense CARE kernel (Newton-Kleinman with Cholesky certification).", -1, care_methods,
    NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__care(void)
{
    PyObject *mod = PyModule_Create(&care_module);
    if (mod == NULL)
        return NULL;
    if (PyModule_AddIntConstant(mod, "MAX_N", NK_MAX_N) || PyModule_AddIntConstant(mod, "MAX_M", NK_MAX_M) ||
        PyModule_AddIntConstant(mod, "OK", NK_OK) ||
        PyModule_AddIntConstant(mod, "NOT_STABILISING", NK_NOT_STABILISING) ||
        PyModule_AddIntConstant(mod, "SINGULAR", NK_SINGULAR) ||
        PyModule_AddIntConstant(mod, "NO_CONVERGENCE", NK_NO_CONVERGENCE)) {
        Py_DECREF(mod);
        return NULL;
    }
    return mod;
}
