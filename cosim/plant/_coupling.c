/* The implicit coupling's preparation at a communication point in one call from Python.
 *
 * cosim/plant/coupling.py defines it in numpy: joint_response (the plant's M^-1 restricted to
 * motions that keep the feet's contact points still, at the actuated joints) and
 * ImplicitStep.prepare (the step's matrix A = I - h Q [C]aa and the four right-hand sides).  There
 * the matrices are 9 x 9 and 6 x 6, and each numpy call costs more than its flops: the two took
 * about 100 of the 175 us the lockstep spends at each communication point.  Here the same
 * equations, in the same order, with LAPACK's dgesv for the three solves -- SciPy's LAPACK,
 * reached through the function pointer SciPy exports for Cython (scipy.linalg.cython_lapack), so
 * no linear algebra is written here -- and plain loops for the small products.  Results equal
 * numpy's to rounding (tests/test_coupling.py compares the two).
 *
 * The per-step torque of the prepared step is here too (torque below).
 *
 * Arrays are numpy's, C order, float64; LAPACK's are column-major, built in a scratch buffer this
 * call allocates (its size follows from n, k and m).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <stdint.h>
#include <string.h>

typedef void (*dgesv_f)(int* n, int* nrhs, double* a, int* lda, int* ipiv, double* b, int* ldb, int* info);

/* The equations of coupling.py's joint_response and ImplicitStep.prepare (see there); ``out`` is
 * offset k | by_time k | by_theta k x k | by_omega k x k, C order. */
static int solve(dgesv_f dgesv, const int n, const int k, const int m, const double* mass, const double* bias,
                 const double* jac, const int64_t* actuated, const double* tau0, const double* stiffness,
                 const double* damping, const double* theta0, const double* omega0, const double* rate,
                 const double h, double* out, double* work, int* ipiv) {
    const int cols = k + 1 + m;  /* [S | c | J^T]: the actuated joints' unit torques, the bias, the contact rows */
    const int rhs = 2 * k + 2;   /* [constant | rate | diag(K) | diag(Q)] */
    double* mc = work;             /* n x n, overwritten by its LU */
    double* x = mc + n * n;        /* n x cols: M^-1 [S | c | J^T] */
    double* a = x + n * cols;      /* m x m: J M^-1 J^T */
    double* y = a + m * m;         /* m x (k + 1): J M^-1 [S | c], then a^-1 times it */
    double* am = y + m * (k + 1);  /* k x k: A */
    double* r = am + k * k;        /* k x rhs */
    int info = 0, nrhs;
    int nn = n, mm = m, kk = k;  /* LAPACK takes every size by address */

    /* joint_response: M X = [S | c | J^T] */
    memcpy(mc, mass, sizeof(double) * (size_t)n * n);  /* symmetric: C order is column-major */
    memset(x, 0, sizeof(double) * (size_t)n * cols);
    for (int j = 0; j < k; j++) x[actuated[j] + j * n] = 1.0;
    for (int i = 0; i < n; i++) x[i + k * n] = bias[i];
    for (int c = 0; c < m; c++)
        for (int i = 0; i < n; i++) x[i + (k + 1 + c) * n] = jac[c * n + i];
    nrhs = cols;
    dgesv(&nn, &nrhs, mc, &nn, ipiv, x, &nn, &info);
    if (info) return info;
    if (m > 0) {
        /* a = J M^-1 J^T, regularised as coupling.py does (two points of one sole are redundant) */
        double trace = 0.0;
        for (int c = 0; c < m; c++)
            for (int rr = 0; rr < m; rr++) {
                double s = 0.0;
                for (int l = 0; l < n; l++) s += jac[rr * n + l] * x[l + (k + 1 + c) * n];
                a[rr + c * m] = s;
            }
        for (int i = 0; i < m; i++) trace += a[i + i * m];
        for (int i = 0; i < m; i++) a[i + i * m] += 1e-9 * trace / m;
        for (int c = 0; c <= k; c++)
            for (int rr = 0; rr < m; rr++) {
                double s = 0.0;
                for (int l = 0; l < n; l++) s += jac[rr * n + l] * x[l + c * n];
                y[rr + c * m] = s;
            }
        nrhs = k + 1;
        dgesv(&mm, &nrhs, a, &mm, ipiv, y, &mm, &info);
        if (info) return info;
        /* the response less what the contacts take: X[:, :k+1] -= (M^-1 J^T) Y */
        for (int c = 0; c <= k; c++)
            for (int l = 0; l < n; l++) {
                double s = 0.0;
                for (int rr = 0; rr < m; rr++) s += x[l + (k + 1 + rr) * n] * y[rr + c * m];
                x[l + c * n] -= s;
            }
    }

    /* ImplicitStep.prepare: A = I - h Q [C]aa, Q = diag(h K + D), and its four right-hand sides */
    memset(r, 0, sizeof(double) * (size_t)k * rhs);
    for (int i = 0; i < k; i++) {
        const double q = h * stiffness[i] + damping[i];
        const double drift = x[actuated[i] + k * n];
        for (int j = 0; j < k; j++) am[i + j * k] = (i == j) - h * q * x[actuated[i] + j * n];
        r[i] = tau0[i] - stiffness[i] * theta0[i] - damping[i] * omega0[i] - h * q * drift;
        r[i + k] = rate ? rate[i] : 0.0;
        r[i + (2 + i) * k] = stiffness[i];
        r[i + (2 + k + i) * k] = q;
    }
    nrhs = rhs;
    dgesv(&kk, &nrhs, am, &kk, ipiv, r, &kk, &info);
    if (info) return info;
    double* offset = out;
    double* by_time = out + k;
    double* by_theta = out + 2 * k;
    double* by_omega = out + 2 * k + k * k;
    for (int i = 0; i < k; i++) {
        offset[i] = r[i];
        by_time[i] = r[i + k];
        for (int j = 0; j < k; j++) {
            by_theta[i * k + j] = r[i + (2 + j) * k];
            by_omega[i * k + j] = r[i + (2 + k + j) * k];
        }
    }
    return 0;
}

/* numpy arrays reach C through the buffer protocol (a pointer and a length, no copy): their
 * addresses through ``ndarray.ctypes`` would cost about 1 us each, more than the work below */
enum { MASS, BIAS, JAC, ACTUATED, TAU0, STIFFNESS, DAMPING, THETA0, OMEGA0, RATE, OUT, N_ARRAYS };
static const char* const NAMES[N_ARRAYS] = {"mass", "bias", "jacobian", "actuated", "tau0", "stiffness", "damping",
                                            "theta0", "omega0", "rate", "out"};
/* the argument position of each array (h sits between rate and out) */
static const int POSITION[N_ARRAYS] = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 12};

static void release(Py_buffer* views, int n) {
    for (int i = 0; i < n; i++)
        if (views[i].obj) PyBuffer_Release(&views[i]);
}

/* o's buffer into *view: C-contiguous (writable if asked), items of ``item`` bytes.  On failure the
 * exception names the function and the array, *view holds nothing, and -1 is returned. */
static int acquire(PyObject* o, Py_buffer* view, int writable, Py_ssize_t item, const char* function,
                   const char* name) {
    if (PyObject_GetBuffer(o, view, PyBUF_C_CONTIGUOUS | (writable ? PyBUF_WRITABLE : 0)) < 0) return -1;
    if (view->itemsize != item) {
        PyErr_Format(PyExc_TypeError, "%s: %s has items of %zd bytes, not %zd", function, name, view->itemsize, item);
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

/* prepare(dgesv, mass, bias, jacobian, actuated, tau0, stiffness, damping, theta0, omega0, rate,
 *         h, out) -> info
 * dgesv: LAPACK's address; mass n x n, bias n, jacobian m x n or None (no contact), actuated k
 * int64 indices into the n degrees of freedom; per joint (k): tau0, stiffness K, damping D,
 * theta0, omega0, rate (tau's drift, or None); out: offset k | by_time k | by_theta k x k |
 * by_omega k x k.  Returns LAPACK's info of the first solve that fails (0: all solved). */
static PyObject* prepare(PyObject* self, PyObject* const* args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 13) {
        PyErr_SetString(PyExc_TypeError, "prepare takes 13 arguments");
        return NULL;
    }
    dgesv_f dgesv = (dgesv_f)PyLong_AsVoidPtr(args[0]);
    const double h = PyFloat_AsDouble(args[11]);
    if (PyErr_Occurred()) return NULL;
    Py_buffer v[N_ARRAYS];
    memset(v, 0, sizeof(v));
    for (int i = 0; i < N_ARRAYS; i++) {
        PyObject* o = args[POSITION[i]];
        if (o == Py_None && (i == JAC || i == RATE)) continue;
        const Py_ssize_t item = i == ACTUATED ? (Py_ssize_t)sizeof(int64_t) : (Py_ssize_t)sizeof(double);
        if (acquire(o, &v[i], i == OUT, item, "prepare", NAMES[i]) < 0) {
            release(v, i);
            return NULL;
        }
    }
    const int n = (int)(v[BIAS].len / (Py_ssize_t)sizeof(double));
    const int k = (int)(v[ACTUATED].len / (Py_ssize_t)sizeof(int64_t));
    const int m = v[JAC].obj && n > 0 ? (int)(v[JAC].len / (Py_ssize_t)sizeof(double) / n) : 0;
    const Py_ssize_t per_joint = (Py_ssize_t)k * (Py_ssize_t)sizeof(double);
    const char* wrong = NULL;
    if (n == 0 || k == 0) wrong = "bias or actuated (empty)";
    else if (v[MASS].len != (Py_ssize_t)n * n * (Py_ssize_t)sizeof(double)) wrong = "mass";
    else if (v[JAC].obj && v[JAC].len != (Py_ssize_t)m * n * (Py_ssize_t)sizeof(double)) wrong = "jacobian";
    else if (v[TAU0].len != per_joint || v[STIFFNESS].len != per_joint || v[DAMPING].len != per_joint
             || v[THETA0].len != per_joint || v[OMEGA0].len != per_joint || (v[RATE].obj && v[RATE].len != per_joint))
        wrong = "a per-joint array";
    else if (v[OUT].len != (Py_ssize_t)(2 * k + 2 * k * k) * (Py_ssize_t)sizeof(double)) wrong = "out";
    for (int i = 0; i < k && !wrong; i++)
        if (((const int64_t*)v[ACTUATED].buf)[i] < 0 || ((const int64_t*)v[ACTUATED].buf)[i] >= n)
            wrong = "actuated (an index outside the degrees of freedom)";
    if (wrong) {
        release(v, N_ARRAYS);
        PyErr_Format(PyExc_ValueError, "prepare: %s is wrong for n = %d, k = %d, m = %d", wrong, n, k, m);
        return NULL;
    }
    const double* mass = v[MASS].buf;
    const double* bias = v[BIAS].buf;
    const double* jac = v[JAC].buf;
    const int64_t* actuated = v[ACTUATED].buf;
    const double* tau0 = v[TAU0].buf;
    const double* stiffness = v[STIFFNESS].buf;
    const double* damping = v[DAMPING].buf;
    const double* theta0 = v[THETA0].buf;
    const double* omega0 = v[OMEGA0].buf;
    const double* rate = v[RATE].buf;
    double* out = v[OUT].buf;
    /* the scratch: the five matrices of solve (see its comments) and LAPACK's pivots */
    const size_t n_work = (size_t)n * n + (size_t)n * (k + 1 + m) + (size_t)m * m + (size_t)m * (k + 1)
                          + (size_t)k * k + (size_t)k * (2 * k + 2);
    double* work = PyMem_Malloc(sizeof(double) * n_work);
    int* ipiv = PyMem_Malloc(sizeof(int) * (size_t)(n + m + k));
    if (!work || !ipiv) {
        PyMem_Free(work);
        PyMem_Free(ipiv);
        release(v, N_ARRAYS);
        return PyErr_NoMemory();
    }
    int info = solve(dgesv, n, k, m, mass, bias, jac, actuated, tau0, stiffness, damping, theta0, omega0, rate, h,
                     out, work, ipiv);
    release(v, N_ARRAYS);
    PyMem_Free(work);
    PyMem_Free(ipiv);
    return PyLong_FromLong(info);
}

/* torque(prepared, theta, omega, elapsed, result): ImplicitStep.torque at the end of a physics
 * step, from prepare's ``out`` (offset | by_time | by_theta | by_omega):
 *     result = offset + by_time elapsed + by_theta theta + by_omega omega.
 * Called at every physics step, where numpy's five calls cost about 5 us and this about 1. */
static PyObject* torque(PyObject* self, PyObject* const* args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 5) {
        PyErr_SetString(PyExc_TypeError, "torque takes 5 arguments");
        return NULL;
    }
    const double elapsed = PyFloat_AsDouble(args[3]);
    if (PyErr_Occurred()) return NULL;
    static const char* const names[4] = {"prepared", "theta", "omega", "result"};
    static const int position[4] = {0, 1, 2, 4};
    Py_buffer v[4];
    memset(v, 0, sizeof(v));
    for (int i = 0; i < 4; i++) {
        if (acquire(args[position[i]], &v[i], i == 3, (Py_ssize_t)sizeof(double), "torque", names[i]) < 0) {
            release(v, i);
            return NULL;
        }
    }
    const int k = (int)(v[1].len / (Py_ssize_t)sizeof(double));
    const Py_ssize_t per_joint = (Py_ssize_t)k * (Py_ssize_t)sizeof(double);
    if (k == 0 || v[2].len != per_joint || v[3].len != per_joint
        || v[0].len != (Py_ssize_t)(2 * k + 2 * k * k) * (Py_ssize_t)sizeof(double)) {
        release(v, 4);
        PyErr_Format(PyExc_ValueError, "torque: prepared, theta, omega and result do not fit k = %d joints", k);
        return NULL;
    }
    const double* prepared = v[0].buf;
    const double* theta = v[1].buf;
    const double* omega = v[2].buf;
    double* result = v[3].buf;
    const double* by_theta = prepared + 2 * k;
    const double* by_omega = by_theta + k * k;
    for (int i = 0; i < k; i++) {
        double sum = prepared[i] + prepared[k + i] * elapsed;
        for (int j = 0; j < k; j++) sum += by_theta[i * k + j] * theta[j] + by_omega[i * k + j] * omega[j];
        result[i] = sum;
    }
    release(v, 4);
    Py_RETURN_NONE;
}

static PyMethodDef methods[] = {
    {"prepare", (PyCFunction)(void (*)(void))prepare, METH_FASTCALL,
     "The implicit coupling's response and prepared step at a communication point (see cosim/plant/coupling.py)."},
    {"torque", (PyCFunction)(void (*)(void))torque, METH_FASTCALL,
     "The prepared step's torque at the end of a physics step (ImplicitStep.torque)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_coupling", NULL, -1, methods, NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__coupling(void) { return PyModule_Create(&module); }
