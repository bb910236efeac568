/* sim_plant._fixedmath: the compiled twin of sim_plant.fixedmath's sincos() and exp().
 *
 * The same IEEE-754 double operations in the same order as the Python (each one rounded,
 * no fused multiply-add: built with -ffp-contract=off), on the constants the Python module
 * computes and hands over in init(), so the results are the Python's bit for bit; only
 * faster (the plant's per-step path calls sincos a dozen times a tick). Arguments the
 * table reduction does not cover (|x| > reduce_max) go back to the Python's exact path.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>

static double sc_p1, sc_p2, sc_p3, sc_inv, sc_max;
static double sc_sin[64], sc_cos[64];
static double s_c[4], c_c[5];
static double ex_l1, ex_l2, ex_inv, ex_max, ex_min;
static double ex_tab[64];
static double e_c[4];
static PyObject *large_fn;      /* Python callable for |x| > sc_max */
static int ready;

static int load_doubles(PyObject *seq, double *out, Py_ssize_t n, const char *what)
{
    PyObject *fast = PySequence_Fast(seq, what);
    if (fast == NULL)
        return -1;
    if (PySequence_Fast_GET_SIZE(fast) != n) {
        PyErr_Format(PyExc_ValueError, "%s: expected %zd values", what, n);
        Py_DECREF(fast);
        return -1;
    }
    for (Py_ssize_t i = 0; i < n; i++) {
        out[i] = PyFloat_AsDouble(PySequence_Fast_GET_ITEM(fast, i));
        if (out[i] == -1.0 && PyErr_Occurred()) {
            Py_DECREF(fast);
            return -1;
        }
    }
    Py_DECREF(fast);
    return 0;
}

static PyObject *fm_init(PyObject *self, PyObject *args)
{
    PyObject *tsin, *tcos, *sc, *cc, *etab, *ec, *large;
    (void)self;
    if (!PyArg_ParseTuple(args, "dddddOOOOdddddOOO", &sc_p1, &sc_p2, &sc_p3, &sc_inv, &sc_max, &tsin, &tcos,
                          &sc, &cc, &ex_l1, &ex_l2, &ex_inv, &ex_max, &ex_min, &etab, &ec, &large))
        return NULL;
    if (load_doubles(tsin, sc_sin, 64, "sin table") || load_doubles(tcos, sc_cos, 64, "cos table")
        || load_doubles(sc, s_c, 4, "sin coefficients") || load_doubles(cc, c_c, 5, "cos coefficients")
        || load_doubles(etab, ex_tab, 64, "exp table") || load_doubles(ec, e_c, 4, "exp coefficients"))
        return NULL;
    Py_XDECREF(large_fn);
    Py_INCREF(large);
    large_fn = large;
    ready = 1;
    Py_RETURN_NONE;
}

static PyObject *fm_sincos(PyObject *self, PyObject *arg)
{
    double x, kd, r, z, s, cm, sa, ca;
    long long k;
    int i;
    (void)self;
    x = PyFloat_AsDouble(arg);
    if (x == -1.0 && PyErr_Occurred())
        return NULL;
    if (!ready) {
        PyErr_SetString(PyExc_RuntimeError, "sim_plant._fixedmath: init() not called");
        return NULL;
    }
    if (!(x >= -sc_max && x <= sc_max)) {
        if (x != x || isinf(x))
            return Py_BuildValue("(dd)", NAN, NAN);
        return PyObject_CallOneArg(large_fn, arg);
    }
    kd = floor(x * sc_inv + 0.5);
    r = ((x - kd * sc_p1) - kd * sc_p2) - kd * sc_p3;
    z = r * r;
    s = r + r * z * (s_c[0] + z * (s_c[1] + z * (s_c[2] + z * s_c[3])));
    cm = z * (c_c[0] + z * (c_c[1] + z * (c_c[2] + z * (c_c[3] + z * c_c[4]))));
    k = (long long)kd;
    if (k == 0)
        return Py_BuildValue("(dd)", s, 1.0 + cm);
    i = (int)(k & 63);      /* two's complement, as Python's k & 63 */
    sa = sc_sin[i];
    ca = sc_cos[i];
    return Py_BuildValue("(dd)", sa + (sa * cm + ca * s), ca + (ca * cm - sa * s));
}

static PyObject *fm_exp(PyObject *self, PyObject *arg)
{
    double x, kd, r, p, t, v;
    long long k, m;
    (void)self;
    x = PyFloat_AsDouble(arg);
    if (x == -1.0 && PyErr_Occurred())
        return NULL;
    if (!ready) {
        PyErr_SetString(PyExc_RuntimeError, "sim_plant._fixedmath: init() not called");
        return NULL;
    }
    if (!(x <= ex_max))
        return PyFloat_FromDouble(x == x ? INFINITY : NAN);
    if (x < ex_min)
        return PyFloat_FromDouble(0.0);
    kd = floor(x * ex_inv + 0.5);
    r = (x - kd * ex_l1) - kd * ex_l2;
    p = r + r * r * (e_c[0] + r * (e_c[1] + r * (e_c[2] + r * e_c[3])));
    k = (long long)kd;
    t = ex_tab[k & 63];
    v = t + t * p;
    m = (k - (k & 63)) / 64;  /* Python's k >> 6 (floor) */
    return PyFloat_FromDouble(ldexp(v, (int)m));
}

static PyMethodDef methods[] = {
    {"init", fm_init, METH_VARARGS, "init(constants...): the tables and coefficients of sim_plant.fixedmath"},
    {"sincos", fm_sincos, METH_O, "sincos(x) -> (sin x, cos x), as sim_plant.fixedmath's Python"},
    {"exp", fm_exp, METH_O, "exp(x), as sim_plant.fixedmath's Python"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_fixedmath",
                                    "compiled twin of sim_plant.fixedmath (sincos, exp)", -1, methods,
                                    NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__fixedmath(void)
{
    return PyModule_Create(&module);
}
