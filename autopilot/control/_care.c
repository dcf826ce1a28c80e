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
 *     SdreKernel(...).step(...): one whole SdreHosmc.update on floats (see the
 *         end of this file); it reuses the Newton-Kleinman code below.
 *
 * Compiled with -ffp-contract=off (setup.py): no multiply-add is fused except
 * the explicit fma() calls that reproduce numpy's products.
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

/* setup.py passes the SHA-256 of this file; configs.kernels refuses a build whose hash is not the file's */
#ifndef SOURCE_SHA256
#define SOURCE_SHA256 "none"
#endif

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

    /* scale = max |M[r][c]| (NaN entries ignored), in four independent running maxima: the same value as
     * one running maximum, without its chain of dependent comparisons */
    double sc[4] = {0.0, 0.0, 0.0, 0.0};
    for (int r = 0; r < N; r++)
        for (int c = 0; c < N; c++) {
            double v = fabs(M[r][c]);
            if (v > sc[c & 3])
                sc[c & 3] = v;
        }
    double scale = sc[0];
    for (int t = 1; t < 4; t++)
        if (sc[t] > scale)
            scale = sc[t];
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

/* ------------------------------------------------------------------ SDRE-HOSMC step */

/*
 * SdreKernel: everything SdreHosmc.update (sdre_hosmc.py) does in one step, for one subsystem, on doubles:
 * the SDC rows of DesignModel.sdc_rows (the inverse-mass products as numpy/OpenBLAS computes 2x2 @ 2xN and
 * 2x2 @ 2 on this machine: C[i][j] = fma(M[i][1], F[1][j], M[i][0] F[0][j]), y[i] = fma(M[i][0], v[0],
 * M[i][1] v[1])), the augmented A_a, B_a (16-17), the warm-started Newton-Kleinman solve of the CARE (18) above
 * with CareSolver.solve's certification (status 0 and residual <= its limit), K = Rinv B^T P (19), P B, u_eq
 * with the feed-forward, sigma, the super-twisting step and the anti-windup of hosmc.py.  Every operation is
 * the Python code's, in its order (sums from 0.0, left to right; Python's float % and min/max); the module is
 * compiled with -ffp-contract=off so that nothing else is fused.  steer() adds Steering's reference model
 * (reference.py reference_step, heading_desired / depth_desired) in front of it.
 *
 * The kernel works on the CareSolver it was made for: it reads solver._warm (no warm start: no attempt), reads
 * the warm start from and writes the certified solution to solver._p (held through the buffer protocol), and
 * does solve()'s fast-path bookkeeping (fast_solves, last_path, last_status, last_iterations, last_residual).
 * When the solve is not certified it changes nothing and returns None (step) or fin None (steer): the caller
 * then runs the Python path, which repeats the attempt and falls back to SciPy.
 */
typedef struct {
    PyObject_HEAD
    int n;      /* dynamic states: 3 (heading) or 4 (depth); the CARE is of size n + 1 */
    int nd;     /* columns of the SDC rows: 2 or 3 */
    int depth;  /* 1: depth subsystem (sinc restoring term, z row of A); 0: heading (angular error, reference) */
    int output; /* index of the output (psi or z) in x */
    int max_iter;
    double minv[2][2], lin[2][3], cst[2][3], fin[2], quad[2];
    double tol, res_limit, k1, k2, fin_max, min_speed;
    double turn_kr, turn_kappa; /* heading: DesignModel.turn_sway (k_r, kappa) of heading_desired's v_d */
    nk_problem pr;   /* Q, Rinv, n + 1, m = 1; A and B rewritten each step */
    PyObject *solver;
    Py_buffer pview; /* solver._p, (n+1) x (n+1), writable */
    double gain[NK_MAX_N];
    unsigned long long steps; /* certified steps so far (gain is that of the last one) */
} SdreKernel;

static PyObject *str_warm, *str_fast_solves, *str_last_path, *str_fast, *str_last_status, *str_last_iterations,
    *str_last_residual, *str_p;

/* Python's float %: fmod, then the divisor's sign (floatobject.c float_rem). */
static double py_mod(double a, double b)
{
    double mod = fmod(a, b);
    if (mod != 0.0) {
        if ((b < 0.0) != (mod < 0.0))
            mod += b;
    } else
        mod = copysign(0.0, b);
    return mod;
}

/* reference.wrap_pi */
static double wrap_pi(double a)
{
    return py_mod(a + Py_MATH_PI, 2.0 * Py_MATH_PI) - Py_MATH_PI; /* Py_MATH_PI == math.pi */
}

/* design_model._sinc */
static double sdc_sinc(double th)
{
    return fabs(th) < 1e-4 ? 1.0 - th * th / 6.0 : sin(th) / th;
}

static int read_floats(PyObject *seq, double *dst, Py_ssize_t count, const char *name)
{
    PyObject *fast = PySequence_Fast(seq, name);
    if (fast == NULL)
        return -1;
    if (PySequence_Fast_GET_SIZE(fast) != count) {
        PyErr_Format(PyExc_ValueError, "%s needs %zd values", name, count);
        Py_DECREF(fast);
        return -1;
    }
    for (Py_ssize_t i = 0; i < count; i++) {
        double v = PyFloat_AsDouble(PySequence_Fast_GET_ITEM(fast, i));
        if (v == -1.0 && PyErr_Occurred()) {
            Py_DECREF(fast);
            return -1;
        }
        if (!isfinite(v)) {
            PyErr_Format(PyExc_ValueError, "%s contains a non-finite value", name);
            Py_DECREF(fast);
            return -1;
        }
        dst[i] = v;
    }
    Py_DECREF(fast);
    return 0;
}

static void sk_dealloc(SdreKernel *self)
{
    if (self->pview.obj != NULL)
        PyBuffer_Release(&self->pview);
    Py_XDECREF(self->solver);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

static PyObject *sk_new(PyTypeObject *type, PyObject *args, PyObject *kwargs)
{
    static char *kwlist[] = {"solver", "depth", "m_inv", "lin", "const", "fin", "quad", "Q", "Rinv", "max_iter",
                             "tol", "res_limit", "k1", "k2", "fin_max", "min_speed", "turn_sway", NULL};
    int depth, max_iter;
    PyObject *o_solver, *o_minv, *o_lin, *o_const, *o_fin, *o_quad, *o_q, *o_turn = NULL;
    double rinv, tol, res_limit, k1, k2, fin_max, min_speed;
    if (!PyArg_ParseTupleAndKeywords(args, kwargs, "OpOOOOOOdidddddd|O:SdreKernel", kwlist, &o_solver, &depth,
                                     &o_minv, &o_lin, &o_const, &o_fin, &o_quad, &o_q, &rinv, &max_iter, &tol,
                                     &res_limit, &k1, &k2, &fin_max, &min_speed, &o_turn))
        return NULL;
    if (max_iter < 1 || !(tol >= 0.0) || !isfinite(tol) || !(rinv > 0.0) || !isfinite(rinv)) {
        PyErr_SetString(PyExc_ValueError, "SdreKernel: bad max_iter, tol or Rinv");
        return NULL;
    }
    SdreKernel *self = (SdreKernel *)type->tp_alloc(type, 0);
    if (self == NULL)
        return NULL;
    self->pview.obj = NULL;
    Py_INCREF(o_solver);
    self->solver = o_solver;
    self->depth = depth;
    self->n = depth ? 4 : 3;
    self->nd = depth ? 3 : 2;
    self->output = depth ? 3 : 2;
    self->max_iter = max_iter;
    self->tol = tol;
    self->res_limit = res_limit;
    self->k1 = k1;
    self->k2 = k2;
    self->fin_max = fin_max;
    self->min_speed = min_speed;
    self->turn_kr = 0.0;
    self->turn_kappa = 0.0;
    self->steps = 0;
    const int n1 = self->n + 1, nd = self->nd;
    double buf[NK_MAX_N * NK_MAX_N];
    memset(&self->pr, 0, sizeof(self->pr));
    memset(self->gain, 0, sizeof(self->gain));
    self->pr.n = n1;
    self->pr.m = 1;
    self->pr.Rinv[IX(0, 0)] = rinv;
    if (read_floats(o_minv, &self->minv[0][0], 4, "m_inv") || read_floats(o_fin, self->fin, 2, "fin") ||
        read_floats(o_quad, self->quad, 2, "quad"))
        goto fail;
    if (o_turn != NULL && o_turn != Py_None) {
        if (read_floats(o_turn, buf, 2, "turn_sway"))
            goto fail;
        self->turn_kr = buf[0], self->turn_kappa = buf[1];
    }
    if (read_floats(o_lin, buf, 2 * nd, "lin"))
        goto fail;
    for (int i = 0; i < 2; i++)
        for (int j = 0; j < nd; j++)
            self->lin[i][j] = buf[i * nd + j];
    if (read_floats(o_const, buf, 2 * nd, "const"))
        goto fail;
    for (int i = 0; i < 2; i++)
        for (int j = 0; j < nd; j++)
            self->cst[i][j] = buf[i * nd + j];
    if (read_floats(o_q, buf, n1 * n1, "Q"))
        goto fail;
    for (int i = 0; i < n1; i++)
        for (int j = 0; j < n1; j++)
            self->pr.Q[IX(i, j)] = buf[i * n1 + j];
    PyObject *o_p = PyObject_GetAttr(o_solver, str_p);
    if (o_p == NULL)
        goto fail;
    const int bad = get_matrix(o_p, &self->pview, "solver._p", 1, n1, n1, NK_MAX_N, NK_MAX_N);
    Py_DECREF(o_p); /* the view keeps its own reference */
    if (bad)
        goto fail;
    return (PyObject *)self;
fail:
    Py_DECREF(self);
    return NULL;
}

static int arg_double(PyObject *o, double *v)
{
    if (PyFloat_CheckExact(o)) {
        *v = PyFloat_AS_DOUBLE(o);
        return 0;
    }
    *v = PyFloat_AsDouble(o);
    return (*v == -1.0 && PyErr_Occurred()) ? -1 : 0;
}

/* CareSolver.solve's bookkeeping of a certified fast solve. */
static int record_fast(PyObject *solver, int iterations, double residual)
{
    PyObject *one = PyLong_FromLong(1), *count = PyObject_GetAttr(solver, str_fast_solves), *next = NULL;
    PyObject *zero = PyLong_FromLong(0), *its = PyLong_FromLong(iterations), *res = PyFloat_FromDouble(residual);
    int rc = -1;
    if (one && count && zero && its && res && (next = PyNumber_InPlaceAdd(count, one)) != NULL &&
        PyObject_SetAttr(solver, str_fast_solves, next) == 0 && PyObject_SetAttr(solver, str_last_path, str_fast) == 0 &&
        PyObject_SetAttr(solver, str_last_status, zero) == 0 &&
        PyObject_SetAttr(solver, str_last_iterations, its) == 0 && PyObject_SetAttr(solver, str_last_residual, res) == 0)
        rc = 0;
    Py_XDECREF(one);
    Py_XDECREF(count);
    Py_XDECREF(next);
    Py_XDECREF(zero);
    Py_XDECREF(its);
    Py_XDECREF(res);
    return rc;
}

/*
 * One SdreHosmc.update on doubles.  xdd NULL: no feed-forward.  out = fin, sigma, u_eq, u_sw, nu_next,
 * e_int_next.  Returns 1 (certified, P, gain and the solver's counters written), 0 (no warm start or not
 * certified: nothing written) or -1 (Python error set).
 */
static int sdre_law(SdreKernel *self, double t_s, int has_tprev, double t_prev, double nu, double e_int,
                    double speed, const double *x, const double *xd, const double *xdd, double out[6])
{
    const int n = self->n, n1 = n + 1, nd = self->nd;
    PyObject *w = PyObject_GetAttr(self->solver, str_warm);
    if (w == NULL)
        return -1;
    const int warm = PyObject_IsTrue(w);
    Py_DECREF(w);
    if (warm <= 0)
        return warm;

    /* base.elapsed */
    double dt = 0.0;
    if (has_tprev) {
        const double d = t_s - t_prev;
        dt = d > 0.0 ? d : 0.0;
    }
    /* error state x_a = [x - x_d, e_int], heading error wrapped */
    double xa[NK_MAX_N];
    for (int i = 0; i < n; i++)
        xa[i] = x[i] - xd[i];
    if (!self->depth)
        xa[2] = wrap_pi(xa[2]);
    xa[n] = e_int;
    const double u = self->min_speed > speed ? self->min_speed : speed; /* max(speed, min_speed) */

    /* DesignModel.sdc_rows: F (2 x nd), then M^-1 F and M^-1 (fin u^2) as numpy computes them */
    double f[2][3];
    f[0][0] = self->lin[0][0] * u + self->cst[0][0] + self->quad[0] * fabs(x[0]);
    f[0][1] = self->lin[0][1] * u + self->cst[0][1];
    f[1][0] = self->lin[1][0] * u + self->cst[1][0];
    f[1][1] = self->lin[1][1] * u + self->cst[1][1] + self->quad[1] * fabs(x[1]);
    if (self->depth) {
        f[0][2] = self->lin[0][2] * u + self->cst[0][2];
        f[1][2] = (self->lin[1][2] * u + self->cst[1][2]) * sdc_sinc(x[2]);
    }
    double ad[2][3], bd[2];
    const double g0 = self->fin[0] * u * u, g1 = self->fin[1] * u * u;
    for (int i = 0; i < 2; i++) {
        for (int j = 0; j < nd; j++)
            ad[i][j] = fma(self->minv[i][1], f[1][j], self->minv[i][0] * f[0][j]);
        bd[i] = fma(self->minv[i][0], g0, self->minv[i][1] * g1);
    }

    /* SdreHosmc._augmented: A_a, B_a */
    nk_problem *pr = &self->pr;
    for (int i = 0; i < n1; i++) {
        for (int j = 0; j < n1; j++)
            pr->A[IX(i, j)] = 0.0;
        pr->B[IX(i, 0)] = 0.0;
    }
    for (int i = 0; i < 2; i++)
        for (int j = 0; j < nd; j++)
            pr->A[IX(i, j)] = ad[i][j];
    pr->A[IX(2, 1)] = 1.0;
    pr->A[IX(n, self->output)] = 1.0;
    if (self->depth) {
        const double th = x[2];
        pr->A[IX(3, 0)] = cos(th);
        pr->A[IX(3, 2)] = -u * sdc_sinc(th);
    }
    pr->B[IX(0, 0)] = bd[0];
    pr->B[IX(1, 0)] = bd[1];

    /* CareSolver.solve's fast path: nk_solve's input checks and symmetrised warm start, Newton-Kleinman, the
     * certification */
    const double *pbuf = (const double *)self->pview.buf;
    for (int i = 0; i < n1; i++) {
        if (!isfinite(pr->B[IX(i, 0)]))
            return 0;
        for (int j = 0; j < n1; j++) {
            if (!isfinite(pr->A[IX(i, j)]) || !isfinite(pbuf[i * n1 + j]))
                return 0;
            pr->P[IX(i, j)] = pbuf[i * n1 + j];
        }
    }
    for (int i = 0; i < n1; i++)
        for (int j = i + 1; j < n1; j++)
            pr->P[IX(i, j)] = pr->P[IX(j, i)] = 0.5 * (pr->P[IX(i, j)] + pr->P[IX(j, i)]);
    int iterations = 0;
    const int status = nk_iterate(pr, self->max_iter, self->tol, &iterations);
    const double residual = riccati_residual(pr, pr->P);
    if (!(status == NK_OK && residual <= self->res_limit))
        return 0;
    double *pdst = (double *)self->pview.buf;
    for (int i = 0; i < n1; i++)
        for (int j = 0; j < n1; j++)
            pdst[i * n1 + j] = pr->P[IX(i, j)];
    double G[S * S], K[S * S];
    gain(pr, pr->P, G, K);
    const double *kl = &K[IX(0, 0)];
    for (int j = 0; j < n1; j++)
        self->gain[j] = kl[j];
    self->steps++;
    if (record_fast(self->solver, iterations, residual) != 0)
        return -1;

    /* SdreHosmc.update after the solve */
    const double b0 = bd[0], b1 = bd[1];
    double pb[NK_MAX_N];
    for (int i = 0; i < n1; i++)
        pb[i] = pr->P[IX(i, 0)] * b0 + pr->P[IX(i, 1)] * b1;
    double s = 0.0;
    for (int i = 0; i < n1; i++)
        s += kl[i] * xa[i];
    double u_eq = -s;
    if (xdd != NULL) { /* B^+ (x_d_dot - A x_d) */
        double s0 = 0.0, s1 = 0.0;
        for (int j = 0; j < nd; j++)
            s0 += ad[0][j] * xd[j];
        for (int j = 0; j < nd; j++)
            s1 += ad[1][j] * xd[j];
        const double r0 = xdd[0] - s0, r1 = xdd[1] - s1;
        u_eq = u_eq + (b0 * r0 + b1 * r1) / (b0 * b0 + b1 * b1);
    }
    s = 0.0;
    for (int i = 0; i < n1; i++)
        s += pb[i] * xa[i];
    const double sigma = s / (b0 * pb[0] + b1 * pb[1]);
    /* hosmc.super_twisting_step */
    const double sgn = sigma != 0.0 ? copysign(1.0, sigma) : 0.0;
    const double v = -self->k1 * sqrt(fabs(sigma)) * sgn + nu;
    double nu_next = nu - self->k2 * sgn * dt;
    const double fm = self->fin_max, total = u_eq + v;
    double fin = -fm > total ? -fm : total; /* min(max(total, -fm), fm) */
    if (fm < fin)
        fin = fm;
    { /* hosmc._anti_windup with gain 1 */
        const double push = (nu_next - nu) / 1.0;
        if (fabs(total) >= fm && push * total > 0.0)
            nu_next = nu;
        const double lim = fabs(1.0) * fm;
        const double lo = nu_next < lim ? nu_next : lim; /* min(lim, nu_next) */
        nu_next = lo > -lim ? lo : -lim;                 /* max(-lim, lo) */
    }
    const double y_err = xa[self->output];
    double e_int_next = e_int + y_err * dt;
    const double push = -kl[n] * y_err;
    if (fabs(total) >= fm && push * total > 0.0)
        e_int_next = e_int;
    out[0] = fin;
    out[1] = sigma;
    out[2] = u_eq;
    out[3] = v;
    out[4] = nu_next;
    out[5] = e_int_next;
    return 1;
}

/* A tuple of count floats. */
static PyObject *float_tuple(const double *v, int count)
{
    PyObject *t = PyTuple_New(count);
    if (t == NULL)
        return NULL;
    for (int i = 0; i < count; i++) {
        PyObject *o = PyFloat_FromDouble(v[i]);
        if (o == NULL) {
            Py_DECREF(t);
            return NULL;
        }
        PyTuple_SET_ITEM(t, i, o);
    }
    return t;
}

/* step(t_s, t_prev, nu, e_int, speed, *x, *x_d[, *x_d_dot]) -> (fin, sigma, u_eq, u_sw, nu_next, e_int_next) | None */
static PyObject *sk_step(SdreKernel *self, PyObject *const *args, Py_ssize_t nargs)
{
    const int n = self->n;
    if (nargs != 5 + 2 * n && nargs != 5 + 3 * n) {
        PyErr_Format(PyExc_TypeError, "step() takes %d or %d arguments (%zd given)", 5 + 2 * n, 5 + 3 * n, nargs);
        return NULL;
    }
    const int has_ff = nargs == 5 + 3 * n;
    double t_s, t_prev = 0.0, nu, e_int, speed, x[4], xd[4], xdd[4], out[6];
    if (arg_double(args[0], &t_s) || (args[1] != Py_None && arg_double(args[1], &t_prev)) ||
        arg_double(args[2], &nu) || arg_double(args[3], &e_int) || arg_double(args[4], &speed))
        return NULL;
    for (int i = 0; i < n; i++)
        if (arg_double(args[5 + i], &x[i]) || arg_double(args[5 + n + i], &xd[i]) ||
            (has_ff && arg_double(args[5 + 2 * n + i], &xdd[i])))
            return NULL;
    const int rc = sdre_law(self, t_s, args[1] != Py_None, t_prev, nu, e_int, speed, x, xd, has_ff ? xdd : NULL, out);
    if (rc < 0)
        return NULL;
    if (rc == 0)
        Py_RETURN_NONE;
    return float_tuple(out, 6);
}

/*
 * steer(t_s, t_prev, nu, e_int, speed, *x, y, y_dot, y_ddot, y_dddot, target, dt, omega, rate_max)
 *     -> (fin, sigma, nu_next, e_int_next, y, y_dot, y_ddot, y_dddot)
 * Steering.step for this subsystem: the reference model (reference_step, angular for heading) advanced by dt
 * if dt > 0, x_d and x_d_dot from it (heading_desired / depth_desired at the law's min_speed), then step().
 * fin, sigma, nu_next and e_int_next are None when step() would return None; the reference state is always
 * the advanced one.
 */
static PyObject *sk_steer(SdreKernel *self, PyObject *const *args, Py_ssize_t nargs)
{
    const int n = self->n;
    if (nargs != 13 + n) {
        PyErr_Format(PyExc_TypeError, "steer() takes %d arguments (%zd given)", 13 + n, nargs);
        return NULL;
    }
    double t_s, t_prev = 0.0, nu, e_int, speed, x[4], ref[4], target, dt, omega, rate_max, out[6];
    if (arg_double(args[0], &t_s) || (args[1] != Py_None && arg_double(args[1], &t_prev)) ||
        arg_double(args[2], &nu) || arg_double(args[3], &e_int) || arg_double(args[4], &speed))
        return NULL;
    for (int i = 0; i < n; i++)
        if (arg_double(args[5 + i], &x[i]))
            return NULL;
    PyObject *const *a = args + 5 + n;
    if (arg_double(a[0], &ref[0]) || arg_double(a[1], &ref[1]) || arg_double(a[2], &ref[2]) ||
        arg_double(a[3], &ref[3]) || arg_double(a[4], &target) || arg_double(a[5], &dt) ||
        arg_double(a[6], &omega) || arg_double(a[7], &rate_max))
        return NULL;
    if (dt > 0.0) { /* reference.reference_step */
        const int angular = !self->depth;
        const double err = angular ? wrap_pi(target - ref[0]) : target - ref[0];
        const double w = omega * err;
        const double lo = w < rate_max ? w : rate_max;                   /* min(rate_max, w) */
        const double rate_cmd = lo > -rate_max ? lo : -rate_max;         /* max(-rate_max, lo) */
        const double acc_cmd = (rate_cmd - ref[1]) * 4.0 * omega;
        const double jerk = (acc_cmd - ref[2]) * 8.0 * omega;
        const double acc = ref[2] + jerk * dt;
        const double y_dot = ref[1] + acc * dt;
        const double y = ref[0] + y_dot * dt;
        ref[0] = angular ? wrap_pi(y) : y;
        ref[1] = y_dot;
        ref[2] = acc;
        ref[3] = jerk;
    }
    double xd[4], xdd[4];
    if (self->depth) { /* reference.depth_desired */
        const double u = self->min_speed > speed ? self->min_speed : speed;
        const double q_d = -ref[2] / u;
        xd[0] = 0.0, xd[1] = q_d, xd[2] = -ref[1] / u, xd[3] = ref[0];
        xdd[0] = 0.0, xdd[1] = -ref[3] / u, xdd[2] = q_d, xdd[3] = ref[1];
    } else { /* reference.heading_desired */
        const double u = self->min_speed > speed ? self->min_speed : speed;
        const int sway = self->turn_kr != 0.0 || self->turn_kappa != 0.0;
        xd[0] = sway ? self->turn_kr * ref[1] + self->turn_kappa * ref[2] / u : 0.0;
        xd[1] = ref[1], xd[2] = ref[0];
        xdd[0] = 0.0, xdd[1] = ref[2], xdd[2] = ref[1];
    }
    const int rc = sdre_law(self, t_s, args[1] != Py_None, t_prev, nu, e_int, speed, x, xd, xdd, out);
    if (rc < 0)
        return NULL;
    PyObject *t = PyTuple_New(8);
    if (t == NULL)
        return NULL;
    const double vals[8] = {out[0], out[1], out[4], out[5], ref[0], ref[1], ref[2], ref[3]};
    for (int i = 0; i < 8; i++) {
        PyObject *o;
        if (i < 4 && rc == 0) {
            o = Py_None;
            Py_INCREF(o);
        } else if ((o = PyFloat_FromDouble(vals[i])) == NULL) {
            Py_DECREF(t);
            return NULL;
        }
        PyTuple_SET_ITEM(t, i, o);
    }
    return t;
}

static PyObject *sk_gain(SdreKernel *self, void *closure)
{
    (void)closure;
    return float_tuple(self->gain, self->n + 1);
}

static PyObject *sk_steps(SdreKernel *self, void *closure)
{
    (void)closure;
    return PyLong_FromUnsignedLongLong(self->steps);
}

PyDoc_STRVAR(sk_step_doc,
"step(t_s, t_prev, nu, e_int, speed, *x, *x_d[, *x_d_dot])\n"
"    -> (fin, sigma, u_eq, u_sw, nu_next, e_int_next) | None\n"
"\n"
"One SdreHosmc.update on floats (t_prev None: first call). None if the solver has no\n"
"warm start or the warm-started solve is not certified (nothing is written then).");

PyDoc_STRVAR(sk_steer_doc,
"steer(t_s, t_prev, nu, e_int, speed, *x, y, y_dot, y_ddot, y_dddot, target, dt, omega, rate_max)\n"
"    -> (fin, sigma, nu_next, e_int_next, y, y_dot, y_ddot, y_dddot)\n"
"\n"
"Steering.step for this subsystem: the reference model advanced by dt (if dt > 0; angular\n"
"for heading), x_d and x_d_dot from it, then step(). The first four are None where step()\n"
"would return None; the reference state is always the advanced one.");

static PyMethodDef sk_methods[] = {
    {"step", (PyCFunction)(void (*)(void))sk_step, METH_FASTCALL, sk_step_doc},
    {"steer", (PyCFunction)(void (*)(void))sk_steer, METH_FASTCALL, sk_steer_doc},
    {NULL, NULL, 0, NULL},
};

static PyGetSetDef sk_getset[] = {
    {"gain", (getter)sk_gain, NULL, "K (19) of the last certified step, a tuple of n + 1 floats", NULL},
    {"steps", (getter)sk_steps, NULL, "number of certified steps so far", NULL},
    {NULL, NULL, NULL, NULL, NULL},
};

PyDoc_STRVAR(sk_doc,
"SdreKernel(solver, depth, m_inv, lin, const, fin, quad, Q, Rinv, max_iter, tol, res_limit, k1, k2,\n"
"           fin_max, min_speed[, turn_sway])\n"
"\n"
"Compiled SdreHosmc.update of one subsystem (eqs. 16-19 and the super-twisting step), bit for bit.\n"
"solver: the law's CareSolver (its _p, _warm and counters are used); m_inv (4), lin and const (2 nd),\n"
"fin and quad (2), Q ((n+1)^2): flat row-major float sequences; turn_sway (heading): the (k_r, kappa) of\n"
"DesignModel.turn_sway that steer()'s heading_desired puts in v_d (default (0, 0): v_d = 0).");

static PyTypeObject SdreKernelType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "autopilot.control._care.SdreKernel",
    .tp_basicsize = sizeof(SdreKernel),
    .tp_dealloc = (destructor)sk_dealloc,
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = sk_doc,
    .tp_methods = sk_methods,
    .tp_getset = sk_getset,
    .tp_new = sk_new,
};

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
    if (PyModule_AddStringConstant(mod, "SOURCE_SHA256", SOURCE_SHA256) < 0) {
        Py_DECREF(mod);
        return NULL;
    }
    if (PyModule_AddIntConstant(mod, "MAX_N", NK_MAX_N) || PyModule_AddIntConstant(mod, "MAX_M", NK_MAX_M) ||
        PyModule_AddIntConstant(mod, "OK", NK_OK) ||
        PyModule_AddIntConstant(mod, "NOT_STABILISING", NK_NOT_STABILISING) ||
        PyModule_AddIntConstant(mod, "SINGULAR", NK_SINGULAR) ||
        PyModule_AddIntConstant(mod, "NO_CONVERGENCE", NK_NO_CONVERGENCE)) {
        Py_DECREF(mod);
        return NULL;
    }
    if (!(str_warm = PyUnicode_InternFromString("_warm")) ||
        !(str_fast_solves = PyUnicode_InternFromString("fast_solves")) ||
        !(str_last_path = PyUnicode_InternFromString("last_path")) ||
        !(str_fast = PyUnicode_InternFromString("fast")) ||
        !(str_last_status = PyUnicode_InternFromString("last_status")) ||
        !(str_last_iterations = PyUnicode_InternFromString("last_iterations")) ||
        !(str_last_residual = PyUnicode_InternFromString("last_residual")) ||
        !(str_p = PyUnicode_InternFromString("_p")) || PyType_Ready(&SdreKernelType) < 0 ||
        PyModule_AddType(mod, &SdreKernelType) < 0) {
        Py_DECREF(mod);
        return NULL;
    }
    return mod;
}
