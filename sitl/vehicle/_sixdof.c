/*
 * _sixdof.c - compiled RK4 step of the 6-DOF NPS AUV model of sitl/vehicle/dynamics.py.
 *
 * The Python class SixDofModel stays the reference; this kernel evaluates the very same
 * formulas, term by term and in the same order of operations, from the arrays the Python
 * model precomputes in its __init__:
 *
 *     M nu_dot + C_RB(nu) nu + [measured derivative terms + cross-flow] + g(eta) = tau
 *     eta_dot = J(eta) nu,  actuator_dot = clip((sat(cmd) - actuator) / T, -rate, rate)
 *
 * State x (17): nu (u v w p q r), eta (N E D phi theta psi), actuators (rudder, stern,
 * bow port, bow starboard [rad], propeller [rpm]).
 *
 * Plain CPython C API + buffer protocol (no numpy C API, builds without numpy headers).
 * No allocation in the hot path (parameters and cross-flow scratch live in the Model
 * object, created once); the GIL is kept (one step takes a few microseconds).
 *
 * Python API
 * ----------
 *     m = Model(m_inv, m_rb, m_a3, coeff, dof, idx, cf_x, cf_k, cf_cdy_h, cf_cdz_w,
 *               prop_k, prop_r2_cd0, prop_ct, prop_sqrt_ct1, weight, buoyancy, r_g, r_b,
 *               limit, inv_lag, rate, prop_u_min[, prop_drag_scale], half_height=h2[, surface_damping=c])
 *     m.step(x, command, current_ned, tau_ext, dt, out) -> out
 *         one RK4 step; the command is saturated to +-limit and held over the step.
 *     m.derivative(x, command_sat, current_ned, tau_ext, out) -> out
 *         x_dot for an already saturated command (SixDofModel.derivative).
 *
 * Per-call arrays: 1-D C-contiguous float64 buffers, x (17), command (5), current_ned (3),
 * tau_ext (6), out (17, writable; may be the same array as x: inputs are copied first).
 * Wrong type / dtype -> TypeError; wrong shape, non-contiguous, read-only out, non-finite
 * or non-positive dt -> ValueError.  State values are not checked (NaN propagates exactly
 * as in the numpy code: the clips and the propeller floor keep a NaN).
 *
 * Model parameters (all float64 unless noted; checked for shape and finiteness):
 *     m_inv (6,6)  inverse of M = M_RB + M_A        m_rb (6,6)  rigid-body mass matrix
 *     m_a3 (6,3)   first three columns of M_A       coeff (n)   value * r_k per derivative
 *     dof (n) int  0..5 (X Y Z K M N)               idx (n,5) int  factors, indices into
 *                  z = [1, u_r, v_r, w_r, p, q, r, dr, ds, db2, eps] (0 = unused slot)
 *     cf_x (ns)    strip centres                    cf_k  0.5 rho dx
 *     cf_cdy_h     cdy * height                     cf_cdz_w  cdz * width
 *     prop_k       advance k [m]                    prop_r2_cd0  r2 * cd0
 *     prop_drag_scale  factor on the |u| u hull drag (optional, 1)
 *     prop_ct      ct_coeff L^2 / 2                 prop_sqrt_ct1  sqrt(ct + 1) - 1
 *     weight, buoyancy [N], r_g (3), r_b (3) [m]
 *     half_height  half the hull's height [m], > 0 (must be given): above this origin depth the
 *                  buoyancy is B clip((z + h2) / (2 h2), 0, 1) (the sea surface, SixDofModel.restoring)
 *     surface_damping  heave damping [N s/m] while -h2 < z < h2 (optional, 0)
 *     limit (5), inv_lag (5), rate (5)             actuator saturation, 1/lag, rate limit
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

/* setup.py passes the SHA-256 of this file; configs.kernels refuses a build whose hash is not the file's */
#ifndef SOURCE_SHA256
#define SOURCE_SHA256 "none"
#endif

#include <math.h>
#include <string.h>

/* Keep a*b+c as two roundings, like numpy/CPython, where the compiler could contract to FMA. */
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#elif defined(__GNUC__)
#pragma GCC optimize("fp-contract=off")
#endif

#define N_STATE 17
#define N_ACT 5
#define N_FACTORS 5
#define N_Z 11

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

typedef struct {
    double coeff;
    int dof;
    int nf;            /* number of non-constant factors */
    int f[N_FACTORS];  /* their indices into z, in the table's order */
} term_t;

typedef struct {
    PyObject_HEAD
    double m_inv[36], m_rb[36], m_a3[18];
    Py_ssize_t n_terms;
    term_t *terms;
    Py_ssize_t n_strips;
    double *cf_x;     /* n_strips */
    double *scratch;  /* 4 * n_strips: fy, fz, x fy, x fz */
    double cf_k, cf_cdy_h, cf_cdz_w;
    double prop_k, prop_r2_cd0, prop_ct, prop_sqrt_ct1, prop_u_min, prop_drag_scale;
    double wb;        /* W - B */
    double gw[3];     /* r_g[i] W - r_b[i] B */
    double weight, buoyancy, rg[3], rb[3];
    double half_h;    /* half the hull's height: above depth half_h the hull breaches */
    double surf_c;    /* heave damping while breaching [N s/m] */
    double limit[N_ACT], inv_lag[N_ACT], rate[N_ACT];
} ModelObject;

/* ------------------------------------------------------------------ model */

/* numpy's pairwise summation (np.add.reduce of a contiguous float64 vector, initial 0). */
static double pairwise_sum(const double *a, Py_ssize_t n)
{
    if (n < 8) {
        double res = 0.0;
        for (Py_ssize_t i = 0; i < n; i++)
            res += a[i];
        return res;
    }
    if (n <= 128) {
        double r[8];
        Py_ssize_t i;
        for (int j = 0; j < 8; j++)
            r[j] = a[j];
        for (i = 8; i < n - (n % 8); i += 8)
            for (int j = 0; j < 8; j++)
                r[j] += a[i + j];
        double res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        for (; i < n; i++)
            res += a[i];
        return res;
    }
    Py_ssize_t n2 = n / 2;
    n2 -= n2 % 8;
    return pairwise_sum(a, n2) + pairwise_sum(a + n2, n - n2);
}

static inline double clip(double v, double lo, double hi)
{
    /* np.clip = minimum(maximum(v, lo), hi), NaN propagating */
    if (v < lo)
        return lo;
    if (v > hi)
        return hi;
    return v;
}

/* SixDofModel.propeller_factor */
static void propeller_factor(const ModelObject *m, double u_r, double n_rpm, double *x_prop, double *eps)
{
    const double kn = m->prop_k * n_rpm * 2.0 * M_PI / 60.0;
    *x_prop = m->prop_r2_cd0 * (fabs(kn) * kn - m->prop_drag_scale * fabs(u_r) * u_r);
    if (n_rpm == 0.0) {
        *eps = -1.0;
        return;
    }
    const double au = fabs(u_r);
    const double floor_u = (m->prop_u_min > au) ? m->prop_u_min : au; /* Python max(|u|, u_min) */
    const double u_eff = copysign(floor_u, u_r != 0.0 ? u_r : 1.0);
    const double eta = kn / u_eff;
    const double ct = m->prop_ct * eta * fabs(eta);
    const double sign = copysign(1.0, n_rpm) * copysign(1.0, u_eff);
    *eps = -1.0 + sign * (sqrt(fabs(ct) + 1.0) - 1.0) / m->prop_sqrt_ct1;
}

/* SixDofModel.derivative with current and tau_ext from the environment. */
static void derivative(const ModelObject *m, const double *x, const double *u, const double *cur,
                       const double *tau_ext, double *xd)
{
    const double *nu = x, *act = x + 12;
    const double phi = x[9], theta = x[10], psi = x[11];
    const double cf = cos(phi), sf = sin(phi);
    const double ct = cos(theta), st = sin(theta);
    const double cp = cos(psi), sp = sin(psi);
    const double tt = tan(theta);

    /* rotation_body_to_ned */
    const double R[3][3] = {
        {cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st},
        {sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf},
        {-st, ct * sf, ct * cf},
    };

    /* current in body axes, vc = R^T current; nu_r = nu - [vc, 0] */
    double vc[3], nur[6];
    for (int j = 0; j < 3; j++)
        vc[j] = R[0][j] * cur[0] + R[1][j] * cur[1] + R[2][j] * cur[2];
    for (int i = 0; i < 3; i++) {
        nur[i] = nu[i] - vc[i];
        nur[i + 3] = nu[i + 3];
    }

    double x_prop, eps;
    propeller_factor(m, nur[0], act[4], &x_prop, &eps);

    /* hydrodynamic: sum coeff * prod(z[idx]) per dof (np.bincount order) */
    const double z[N_Z] = {1.0, nur[0], nur[1], nur[2], nur[3], nur[4], nur[5],
                           act[0], act[1], act[2] + act[3], eps};
    double tau[6] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
    for (Py_ssize_t k = 0; k < m->n_terms; k++) {
        const term_t *t = &m->terms[k];
        double prod = 1.0; /* the skipped constant factors are exact 1.0 */
        for (int j = 0; j < t->nf; j++)
            prod *= z[t->f[j]];
        tau[t->dof] += t->coeff * prod;
    }

    /* crossflow */
    {
        const Py_ssize_t ns = m->n_strips;
        double *fy = m->scratch, *fz = fy + ns, *xfy = fz + ns, *xfz = xfy + ns;
        const double mk = -m->cf_k;
        for (Py_ssize_t s = 0; s < ns; s++) {
            const double xs = m->cf_x[s];
            const double vs = nur[1] + xs * nur[5];
            const double ws = nur[2] - xs * nur[4];
            const double ucf = sqrt(vs * vs + ws * ws) + 1e-9;
            const double drag = (m->cf_cdy_h * vs * vs + m->cf_cdz_w * ws * ws) / ucf;
            fy[s] = mk * drag * vs;
            fz[s] = mk * drag * ws;
            xfy[s] = xs * fy[s];
            xfz[s] = xs * fz[s];
        }
        tau[0] += 0.0;
        tau[1] += pairwise_sum(fy, ns);
        tau[2] += pairwise_sum(fz, ns);
        tau[3] += 0.0;
        tau[4] += -pairwise_sum(xfz, ns);
        tau[5] += pairwise_sum(xfy, ns);
    }
    tau[0] += x_prop;

    /* tau += tau_ext - C_RB(nu) nu - g(eta) */
    {
        double a[6], crb[6];
        for (int i = 0; i < 6; i++) {
            double s = 0.0;
            for (int j = 0; j < 6; j++)
                s += m->m_rb[i * 6 + j] * nu[j];
            a[i] = s;
        }
        const double *n1 = nu, *n2 = nu + 3;
        /* nu2 x a1 */
        crb[0] = n2[1] * a[2] - n2[2] * a[1];
        crb[1] = n2[2] * a[0] - n2[0] * a[2];
        crb[2] = n2[0] * a[1] - n2[1] * a[0];
        /* nu1 x a1 + nu2 x a2 */
        crb[3] = (n1[1] * a[2] - n1[2] * a[1]) + (n2[1] * a[5] - n2[2] * a[4]);
        crb[4] = (n1[2] * a[0] - n1[0] * a[2]) + (n2[2] * a[3] - n2[0] * a[5]);
        crb[5] = (n1[0] * a[1] - n1[1] * a[0]) + (n2[0] * a[4] - n2[1] * a[3]);

        double wb = m->wb, gws[3];
        const double *gw = m->gw;
        if (x[8] < m->half_h) { /* SixDofModel.restoring: the buoyancy times the wet share */
            const double h2 = m->half_h;
            const double b = m->buoyancy * clip((x[8] + h2) / (2.0 * h2), 0.0, 1.0);
            wb = m->weight - b;
            for (int i = 0; i < 3; i++)
                gws[i] = m->rg[i] * m->weight - m->rb[i] * b;
            gw = gws;
        }
        const double g[6] = {
            wb * st,
            -wb * ct * sf,
            -wb * ct * cf,
            -gw[1] * ct * cf + gw[2] * ct * sf,
            gw[2] * st + gw[0] * ct * cf,
            -gw[0] * ct * sf - gw[1] * st,
        };
        for (int i = 0; i < 6; i++)
            tau[i] += tau_ext[i] - crb[i] - g[i];
    }

    /* tau += M_A[:, :3] (vc x omega) */
    {
        const double *w = nu + 3;
        const double c[3] = {vc[1] * w[2] - vc[2] * w[1], vc[2] * w[0] - vc[0] * w[2], vc[0] * w[1] - vc[1] * w[0]};
        for (int i = 0; i < 6; i++)
            tau[i] += m->m_a3[i * 3 + 0] * c[0] + m->m_a3[i * 3 + 1] * c[1] + m->m_a3[i * 3 + 2] * c[2];
    }
    if (-m->half_h < x[8] && x[8] < m->half_h) /* breaching: wave radiation damps the heave */
        tau[2] -= m->surf_c * nu[2];

    /* nu_dot = M^-1 tau */
    for (int i = 0; i < 6; i++) {
        double s = 0.0;
        for (int j = 0; j < 6; j++)
            s += m->m_inv[i * 6 + j] * tau[j];
        xd[i] = s;
    }
    /* eta_dot = [R nu1; T nu2] */
    for (int i = 0; i < 3; i++)
        xd[6 + i] = R[i][0] * nu[0] + R[i][1] * nu[1] + R[i][2] * nu[2];
    {
        const double p = nu[3], q = nu[4], r = nu[5];
        xd[9] = 1.0 * p + sf * tt * q + cf * tt * r;
        xd[10] = 0.0 * p + cf * q + (-sf) * r;
        xd[11] = 0.0 * p + sf / ct * q + cf / ct * r;
    }
    /* ActuatorModel.derivative */
    for (int i = 0; i < N_ACT; i++)
        xd[12 + i] = clip((u[i] - act[i]) * m->inv_lag[i], -m->rate[i], m->rate[i]);
}

/* rk4_step of sitl/vehicle/integrator.py with the saturated command held. */
static void rk4(const ModelObject *m, const double *x, const double *u, const double *cur, const double *tau_ext,
                double dt, double *out)
{
    double k1[N_STATE], k2[N_STATE], k3[N_STATE], k4[N_STATE], xt[N_STATE];
    const double h2 = 0.5 * dt, h6 = dt / 6.0;
    derivative(m, x, u, cur, tau_ext, k1);
    for (int i = 0; i < N_STATE; i++)
        xt[i] = x[i] + h2 * k1[i];
    derivative(m, xt, u, cur, tau_ext, k2);
    for (int i = 0; i < N_STATE; i++)
        xt[i] = x[i] + h2 * k2[i];
    derivative(m, xt, u, cur, tau_ext, k3);
    for (int i = 0; i < N_STATE; i++)
        xt[i] = x[i] + dt * k3[i];
    derivative(m, xt, u, cur, tau_ext, k4);
    for (int i = 0; i < N_STATE; i++)
        out[i] = x[i] + h6 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
}

/* ------------------------------------------------------------------ argument handling */

/* 0 not a native float64 format, else 1 */
static int strip_byteorder(const char **fmt)
{
    if (**fmt == '@' || **fmt == '=') {
        (*fmt)++;
    }
    else if (**fmt == '<' || **fmt == '>' || **fmt == '!') {
        const int little = (**fmt == '<');
        const unsigned one = 1;
        const int host_little = *(const unsigned char *)&one == 1;
        if (little != host_little)
            return 0;
        (*fmt)++;
    }
    return 1;
}

static int format_is(const char *fmt, const char *codes)
{
    if (fmt == NULL) /* NULL format means unsigned bytes */
        return 0;
    if (!strip_byteorder(&fmt))
        return 0;
    return fmt[0] != '\0' && fmt[1] == '\0' && strchr(codes, fmt[0]) != NULL;
}

/*
 * Acquire a C-contiguous buffer of ndim dimensions with the given shape (a negative entry:
 * any size >= 0), format among `codes` ("d" float64, "ilq" signed integers).
 * On success view->obj is set and the caller must PyBuffer_Release it.
 */
static int get_array(PyObject *obj, Py_buffer *view, const char *name, const char *codes, int writable, int ndim,
                     Py_ssize_t d0, Py_ssize_t d1)
{
    view->obj = NULL;
    if (!PyObject_CheckBuffer(obj)) {
        PyErr_Format(PyExc_TypeError, "%s must be a %s numpy array (buffer protocol), got %.100s", name,
                     codes[0] == 'd' ? "float64" : "integer", Py_TYPE(obj)->tp_name);
        return -1;
    }
    if (PyObject_GetBuffer(obj, view, PyBUF_RECORDS_RO) != 0) {
        view->obj = NULL;
        PyErr_Clear();
        PyErr_Format(PyExc_TypeError, "%s: cannot read its buffer", name);
        return -1;
    }
    if (!format_is(view->format, codes) ||
        (codes[0] == 'd' ? view->itemsize != 8 : (view->itemsize != 4 && view->itemsize != 8))) {
        PyErr_Format(PyExc_TypeError, "%s must have dtype %s, got buffer format '%s'", name,
                     codes[0] == 'd' ? "float64" : "int32/int64", view->format ? view->format : "B");
        goto fail;
    }
    if (view->ndim != ndim) {
        PyErr_Format(PyExc_ValueError, "%s must be %d-D, got ndim=%d", name, ndim, view->ndim);
        goto fail;
    }
    if ((d0 >= 0 && view->shape[0] != d0) || (ndim == 2 && d1 >= 0 && view->shape[1] != d1)) {
        if (ndim == 1)
            PyErr_Format(PyExc_ValueError, "%s has shape (%zd,), expected (%zd,)", name, view->shape[0], d0);
        else
            PyErr_Format(PyExc_ValueError, "%s has shape (%zd, %zd), expected (%zd, %zd)", name, view->shape[0],
                         view->shape[1], d0 >= 0 ? d0 : view->shape[0], d1 >= 0 ? d1 : view->shape[1]);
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
    return 0;
fail:
    PyBuffer_Release(view);
    view->obj = NULL;
    return -1;
}

static void release(Py_buffer *v)
{
    if (v->obj != NULL)
        PyBuffer_Release(v);
}

static int copy_finite(double *dst, const Py_buffer *v, const char *name)
{
    const double *src = (const double *)v->buf;
    const Py_ssize_t n = v->len / 8;
    for (Py_ssize_t i = 0; i < n; i++) {
        if (!isfinite(src[i])) {
            PyErr_Format(PyExc_ValueError, "%s contains a non-finite value", name);
            return -1;
        }
        dst[i] = src[i];
    }
    return 0;
}

static long long int_at(const Py_buffer *v, Py_ssize_t i)
{
    if (v->itemsize == 4)
        return ((const int *)v->buf)[i];
    return ((const long long *)v->buf)[i];
}

static int finite_scalar(double v, const char *name)
{
    if (!isfinite(v)) {
        PyErr_Format(PyExc_ValueError, "%s must be finite", name);
        return -1;
    }
    return 0;
}

/* ------------------------------------------------------------------ Model type */

static void Model_dealloc(ModelObject *self)
{
    PyMem_Free(self->terms);
    PyMem_Free(self->cf_x);
    PyMem_Free(self->scratch);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

static PyObject *Model_new(PyTypeObject *type, PyObject *args, PyObject *kwargs)
{
    static char *kwlist[] = {"m_inv", "m_rb", "m_a3", "coeff", "dof", "idx", "cf_x", "cf_k", "cf_cdy_h",
                             "cf_cdz_w", "prop_k", "prop_r2_cd0", "prop_ct", "prop_sqrt_ct1", "weight",
                             "buoyancy", "r_g", "r_b", "limit", "inv_lag", "rate", "prop_u_min", "prop_drag_scale",
                             "half_height", "surface_damping", NULL};
    PyObject *o_minv, *o_mrb, *o_ma3, *o_coeff, *o_dof, *o_idx, *o_cfx, *o_rg, *o_rb, *o_lim, *o_lag, *o_rate;
    double cf_k, cf_cdy_h, cf_cdz_w, prop_k, prop_r2_cd0, prop_ct, prop_sqrt_ct1, weight, buoyancy, prop_u_min;
    double prop_drag_scale = 1.0, half_height = 0.0, surface_damping = 0.0;
    if (!PyArg_ParseTupleAndKeywords(args, kwargs, "OOOOOOOdddddddddOOOOOd|ddd:Model", kwlist, &o_minv, &o_mrb, &o_ma3,
                                     &o_coeff, &o_dof, &o_idx, &o_cfx, &cf_k, &cf_cdy_h, &cf_cdz_w, &prop_k,
                                     &prop_r2_cd0, &prop_ct, &prop_sqrt_ct1, &weight, &buoyancy, &o_rg, &o_rb,
                                     &o_lim, &o_lag, &o_rate, &prop_u_min, &prop_drag_scale,
                                     &half_height, &surface_damping))
        return NULL;
    if (finite_scalar(cf_k, "cf_k") || finite_scalar(cf_cdy_h, "cf_cdy_h") || finite_scalar(cf_cdz_w, "cf_cdz_w") ||
        finite_scalar(prop_k, "prop_k") || finite_scalar(prop_r2_cd0, "prop_r2_cd0") ||
        finite_scalar(prop_ct, "prop_ct") || finite_scalar(prop_sqrt_ct1, "prop_sqrt_ct1") ||
        finite_scalar(weight, "weight") || finite_scalar(buoyancy, "buoyancy") ||
        finite_scalar(prop_u_min, "prop_u_min") || finite_scalar(prop_drag_scale, "prop_drag_scale") ||
        finite_scalar(half_height, "half_height") || finite_scalar(surface_damping, "surface_damping"))
        return NULL;
    if (!(half_height > 0.0)) {
        PyErr_SetString(PyExc_ValueError, "half_height must be > 0");
        return NULL;
    }
    if (!(prop_u_min > 0.0)) {
        PyErr_SetString(PyExc_ValueError, "prop_u_min must be > 0");
        return NULL;
    }

    Py_buffer v_minv, v_mrb, v_ma3, v_coeff, v_dof, v_idx, v_cfx, v_rg, v_rb, v_lim, v_lag, v_rate;
    Py_buffer *all[] = {&v_minv, &v_mrb, &v_ma3, &v_coeff, &v_dof, &v_idx,
                        &v_cfx, &v_rg, &v_rb, &v_lim, &v_lag, &v_rate};
    for (size_t i = 0; i < sizeof(all) / sizeof(all[0]); i++)
        all[i]->obj = NULL;
    ModelObject *self = NULL;
    double rg[3], rb[3];

    if (get_array(o_minv, &v_minv, "m_inv", "d", 0, 2, 6, 6) || get_array(o_mrb, &v_mrb, "m_rb", "d", 0, 2, 6, 6) ||
        get_array(o_ma3, &v_ma3, "m_a3", "d", 0, 2, 6, 3) || get_array(o_coeff, &v_coeff, "coeff", "d", 0, 1, -1, 0))
        goto fail;
    const Py_ssize_t n = v_coeff.shape[0];
    if (get_array(o_dof, &v_dof, "dof", "ilq", 0, 1, n, 0) ||
        get_array(o_idx, &v_idx, "idx", "ilq", 0, 2, n, N_FACTORS) ||
        get_array(o_cfx, &v_cfx, "cf_x", "d", 0, 1, -1, 0) || get_array(o_rg, &v_rg, "r_g", "d", 0, 1, 3, 0) ||
        get_array(o_rb, &v_rb, "r_b", "d", 0, 1, 3, 0) || get_array(o_lim, &v_lim, "limit", "d", 0, 1, N_ACT, 0) ||
        get_array(o_lag, &v_lag, "inv_lag", "d", 0, 1, N_ACT, 0) ||
        get_array(o_rate, &v_rate, "rate", "d", 0, 1, N_ACT, 0))
        goto fail;
    const Py_ssize_t ns = v_cfx.shape[0];
    if (ns < 1) {
        PyErr_SetString(PyExc_ValueError, "cf_x must have at least one strip");
        goto fail;
    }

    self = (ModelObject *)type->tp_alloc(type, 0);
    if (self == NULL)
        goto fail;
    self->terms = NULL;
    self->cf_x = self->scratch = NULL;
    self->n_terms = n;
    self->n_strips = ns;
    self->terms = (term_t *)PyMem_Malloc((size_t)(n > 0 ? n : 1) * sizeof(term_t));
    self->cf_x = (double *)PyMem_Malloc((size_t)ns * sizeof(double));
    self->scratch = (double *)PyMem_Malloc((size_t)ns * 4 * sizeof(double));
    if (self->terms == NULL || self->cf_x == NULL || self->scratch == NULL) {
        PyErr_NoMemory();
        goto fail;
    }
    if (copy_finite(self->m_inv, &v_minv, "m_inv") || copy_finite(self->m_rb, &v_mrb, "m_rb") ||
        copy_finite(self->m_a3, &v_ma3, "m_a3") || copy_finite(self->cf_x, &v_cfx, "cf_x") ||
        copy_finite(rg, &v_rg, "r_g") || copy_finite(rb, &v_rb, "r_b") ||
        copy_finite(self->limit, &v_lim, "limit") || copy_finite(self->inv_lag, &v_lag, "inv_lag") ||
        copy_finite(self->rate, &v_rate, "rate"))
        goto fail;
    for (int i = 0; i < N_ACT; i++) {
        if (!(self->limit[i] >= 0.0) || !(self->rate[i] >= 0.0)) {
            PyErr_SetString(PyExc_ValueError, "limit and rate must be >= 0");
            goto fail;
        }
    }
    const double *coeff = (const double *)v_coeff.buf;
    for (Py_ssize_t k = 0; k < n; k++) {
        term_t *t = &self->terms[k];
        if (!isfinite(coeff[k])) {
            PyErr_SetString(PyExc_ValueError, "coeff contains a non-finite value");
            goto fail;
        }
        const long long d = int_at(&v_dof, k);
        if (d < 0 || d > 5) {
            PyErr_Format(PyExc_ValueError, "dof[%zd] = %lld is outside 0..5", k, d);
            goto fail;
        }
        t->coeff = coeff[k];
        t->dof = (int)d;
        t->nf = 0;
        for (int j = 0; j < N_FACTORS; j++) {
            const long long f = int_at(&v_idx, k * N_FACTORS + j);
            if (f < 0 || f >= N_Z) {
                PyErr_Format(PyExc_ValueError, "idx[%zd, %d] = %lld is outside 0..%d", k, j, f, N_Z - 1);
                goto fail;
            }
            if (f != 0)
                t->f[t->nf++] = (int)f;
        }
    }
    self->cf_k = cf_k;
    self->cf_cdy_h = cf_cdy_h;
    self->cf_cdz_w = cf_cdz_w;
    self->prop_k = prop_k;
    self->prop_r2_cd0 = prop_r2_cd0;
    self->prop_ct = prop_ct;
    self->prop_sqrt_ct1 = prop_sqrt_ct1;
    self->prop_u_min = prop_u_min;
    self->prop_drag_scale = prop_drag_scale;
    self->wb = weight - buoyancy;
    for (int i = 0; i < 3; i++) {
        self->gw[i] = rg[i] * weight - rb[i] * buoyancy;
        self->rg[i] = rg[i];
        self->rb[i] = rb[i];
    }
    self->weight = weight;
    self->buoyancy = buoyancy;
    self->half_h = half_height;
    self->surf_c = surface_damping;

    for (size_t i = 0; i < sizeof(all) / sizeof(all[0]); i++)
        release(all[i]);
    return (PyObject *)self;

fail:
    for (size_t i = 0; i < sizeof(all) / sizeof(all[0]); i++)
        release(all[i]);
    Py_XDECREF(self);
    return NULL;
}

/* Shared argument handling of step/derivative (fast call). */
static PyObject *run(ModelObject *self, PyObject *const *args, Py_ssize_t nargs, int is_step)
{
    const char *fname = is_step ? "step" : "derivative";
    const Py_ssize_t want = is_step ? 6 : 5;
    if (nargs != want) {
        PyErr_Format(PyExc_TypeError,
                     is_step ? "step(x, command, current_ned, tau_ext, dt, out) takes 6 arguments (%zd given)"
                             : "derivative(x, command_sat, current_ned, tau_ext, out) takes 5 arguments (%zd given)",
                     nargs);
        return NULL;
    }
    double dt = 0.0;
    if (is_step) {
        dt = PyFloat_AsDouble(args[4]);
        if (dt == -1.0 && PyErr_Occurred()) {
            PyErr_Clear();
            PyErr_Format(PyExc_TypeError, "%s: dt must be a real number, got %.100s", fname, Py_TYPE(args[4])->tp_name);
            return NULL;
        }
        if (!isfinite(dt) || !(dt > 0.0)) {
            PyErr_SetString(PyExc_ValueError, "step: dt must be finite and > 0");
            return NULL;
        }
    }
    PyObject *o_out = args[want - 1];
    Py_buffer vx, vu, vc, vt, vo;
    vx.obj = vu.obj = vc.obj = vt.obj = vo.obj = NULL;
    PyObject *result = NULL;
    if (get_array(args[0], &vx, "x", "d", 0, 1, N_STATE, 0) ||
        get_array(args[1], &vu, is_step ? "command" : "command_sat", "d", 0, 1, N_ACT, 0) ||
        get_array(args[2], &vc, "current_ned", "d", 0, 1, 3, 0) ||
        get_array(args[3], &vt, "tau_ext", "d", 0, 1, 6, 0) ||
        get_array(o_out, &vo, "out", "d", 1, 1, N_STATE, 0))
        goto done;
    {
        /* copy the inputs first: out may alias any of them */
        double x[N_STATE], u[N_ACT], cur[3], tau_ext[6];
        memcpy(x, vx.buf, sizeof(x));
        memcpy(u, vu.buf, sizeof(u));
        memcpy(cur, vc.buf, sizeof(cur));
        memcpy(tau_ext, vt.buf, sizeof(tau_ext));
        double *out = (double *)vo.buf;
        if (is_step) {
            double us[N_ACT];
            for (int i = 0; i < N_ACT; i++) /* ActuatorModel.saturate */
                us[i] = clip(u[i], -self->limit[i], self->limit[i]);
            rk4(self, x, us, cur, tau_ext, dt, out);
        }
        else {
            derivative(self, x, u, cur, tau_ext, out);
        }
    }
    Py_INCREF(o_out);
    result = o_out;
done:
    release(&vx);
    release(&vu);
    release(&vc);
    release(&vt);
    release(&vo);
    return result;
}

static PyObject *Model_step(ModelObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    return run(self, args, nargs, 1);
}

static PyObject *Model_derivative(ModelObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    return run(self, args, nargs, 0);
}

static PyObject *Model_get_n_terms(ModelObject *self, void *closure)
{
    (void)closure;
    return PyLong_FromSsize_t(self->n_terms);
}

static PyObject *Model_get_n_strips(ModelObject *self, void *closure)
{
    (void)closure;
    return PyLong_FromSsize_t(self->n_strips);
}

PyDoc_STRVAR(step_doc,
"step(x, command, current_ned, tau_ext, dt, out) -> out\n"
"\n"
"One RK4 step of the 6-DOF model.  The command (5) is saturated to +-limit and held over\n"
"the step.  x (17), command (5), current_ned (3), tau_ext (6), out (17, writable): 1-D\n"
"C-contiguous float64.  out may be x itself.  dt must be finite and > 0.");

PyDoc_STRVAR(derivative_doc,
"derivative(x, command_sat, current_ned, tau_ext, out) -> out\n"
"\n"
"x_dot = f(x, command_sat) for an already saturated command (SixDofModel.derivative).");

static PyMethodDef Model_methods[] = {
    {"step", (PyCFunction)(void (*)(void))Model_step, METH_FASTCALL, step_doc},
    {"derivative", (PyCFunction)(void (*)(void))Model_derivative, METH_FASTCALL, derivative_doc},
    {NULL, NULL, 0, NULL},
};

static PyGetSetDef Model_getset[] = {
    {"n_terms", (getter)Model_get_n_terms, NULL, "number of hydrodynamic derivative terms", NULL},
    {"n_strips", (getter)Model_get_n_strips, NULL, "number of cross-flow strips", NULL},
    {NULL, NULL, NULL, NULL, NULL},
};

PyDoc_STRVAR(Model_doc,
"Model(m_inv, m_rb, m_a3, coeff, dof, idx, cf_x, cf_k, cf_cdy_h, cf_cdz_w, prop_k,\n"
"      prop_r2_cd0, prop_ct, prop_sqrt_ct1, weight, buoyancy, r_g, r_b, limit, inv_lag, rate, prop_u_min,\n"
"      prop_drag_scale=1.0)\n"
"\n"
"The NPS AUV 6-DOF model of sitl.vehicle.dynamics.SixDofModel with its parameters parsed\n"
"once into a C struct.  See the module source for the meaning of each array.");

static PyTypeObject ModelType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "sitl.vehicle._sixdof.Model",
    .tp_basicsize = sizeof(ModelObject),
    .tp_itemsize = 0,
    .tp_dealloc = (destructor)Model_dealloc,
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = Model_doc,
    .tp_methods = Model_methods,
    .tp_getset = Model_getset,
    .tp_new = Model_new,
};

static struct PyModuleDef sixdof_module = {
    PyModuleDef_HEAD_INIT, "_sixdof", "Compiled RK4 step of the 6-DOF NPS AUV model (sitl.vehicle.dynamics).", -1,
    NULL, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__sixdof(void)
{
    if (PyType_Ready(&ModelType) < 0)
        return NULL;
    PyObject *mod = PyModule_Create(&sixdof_module);
    if (mod == NULL)
        return NULL;
    Py_INCREF(&ModelType);
    if (PyModule_AddObject(mod, "Model", (PyObject *)&ModelType) < 0) {
        Py_DECREF(&ModelType);
        Py_DECREF(mod);
        return NULL;
    }
    if (PyModule_AddStringConstant(mod, "SOURCE_SHA256", SOURCE_SHA256) < 0) {
        Py_DECREF(mod);
        return NULL;
    }
    if (PyModule_AddIntConstant(mod, "N_STATE", N_STATE) || PyModule_AddIntConstant(mod, "N_ACT", N_ACT) ||
        PyModule_AddIntConstant(mod, "N_FACTORS", N_FACTORS)) {
        Py_DECREF(mod);
        return NULL;
    }
    return mod;
}
