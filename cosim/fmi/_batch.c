/* One communication point of several Co-Simulation FMU instances in one call from Python.
 *
 * The master's lockstep exchanges with every actuator instance at every communication point:
 * inputs in (SetReal), outputs out (GetReal), optionally each joint's dtau/dtheta and dtau/domega
 * (GetDirectionalDerivative), then DoStep and, with the derivatives, each torque again (GetReal)
 * for its drift over the step at the held inputs.  From Python that is three or more ctypes calls per
 * instance, about 0.8 us each, which for six DC joints at a 0.25 ms physics step cost as much as
 * the FMUs' own work and a third of PyBullet's step.  Here the same calls, in the same order and
 * on the same buffers, are made from C: the results are bit for bit those of the Python path
 * (cosim/fmi/batch.py keeps it, and tests/test_batch.py compares the two).
 *
 * Nothing here knows a model: the plan is a table of addresses that batch.py builds from FMPy's
 * loaded instances (function pointers of the FMU's binary, its component, the value references
 * and the numpy buffers the instances already own).  FMI 2.0 and 3.0 differ only in signatures.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>
#include <math.h>

typedef int (*set2_f)(void*, const uint32_t*, size_t, const double*);
typedef int (*get2_f)(void*, const uint32_t*, size_t, double*);
typedef int (*dd2_f)(void*, const uint32_t*, size_t, const uint32_t*, size_t, const double*, double*);
typedef int (*step2_f)(void*, double, double, int);
typedef int (*set3_f)(void*, const uint32_t*, size_t, const double*, size_t);
typedef int (*get3_f)(void*, const uint32_t*, size_t, double*, size_t);
typedef int (*dd3_f)(void*, const uint32_t*, size_t, const uint32_t*, size_t, const double*, size_t, double*, size_t);
typedef int (*step3_f)(void*, double, double, bool, bool*, bool*, bool*, double*);

/* One instance's row of the plan: int64 words, in this order (batch.py's PLAN_FIELDS). */
enum {
    P_FMI3, P_SET, P_GET, P_DERIVATIVE, P_STEP, P_COMPONENT,
    P_N_IN, P_N_OUT, P_IN_VR, P_OUT_VR, P_SOURCES, P_IN_VALUES, P_OUT_VALUES,
    P_N_JOINTS, P_JOINTS, P_TRAIL, P_WIDTH
};
/* what failed, for batch.py's message (same words as FmuInstance's) */
enum { CALL_SET = 0, CALL_GET = 1, CALL_DERIVATIVE = 2, CALL_STEP = 3 };

#define PTR(type, word) ((type)(intptr_t)(word))

static int derivative(const int64_t* p, uint32_t unknown, uint32_t known, double* out) {
    const double seed = 1.0;
    if (p[P_FMI3])
        return PTR(dd3_f, p[P_DERIVATIVE])(PTR(void*, p[P_COMPONENT]), &unknown, 1, &known, 1, &seed, 1, out, 1);
    return PTR(dd2_f, p[P_DERIVATIVE])(PTR(void*, p[P_COMPONENT]), &unknown, 1, &known, 1, &seed, out);
}

/* the instance's SetReal / SetFloat64 of its in_values, GetReal / GetFloat64 into its out_values */
static int set_inputs(const int64_t* p) {
    void* component = PTR(void*, p[P_COMPONENT]);
    const size_t n = (size_t)p[P_N_IN];
    const uint32_t* vr = PTR(const uint32_t*, p[P_IN_VR]);
    const double* values = PTR(const double*, p[P_IN_VALUES]);
    return p[P_FMI3] ? PTR(set3_f, p[P_SET])(component, vr, n, values, n) : PTR(set2_f, p[P_SET])(component, vr, n, values);
}

/* one output (value reference vr) into *value, apart from the instance's out_values */
static int get_one(const int64_t* p, uint32_t vr, double* value) {
    void* component = PTR(void*, p[P_COMPONENT]);
    return p[P_FMI3] ? PTR(get3_f, p[P_GET])(component, &vr, 1, value, 1) : PTR(get2_f, p[P_GET])(component, &vr, 1, value);
}

static int get_outputs(const int64_t* p) {
    void* component = PTR(void*, p[P_COMPONENT]);
    const size_t n = (size_t)p[P_N_OUT];
    const uint32_t* vr = PTR(const uint32_t*, p[P_OUT_VR]);
    double* values = PTR(double*, p[P_OUT_VALUES]);
    return p[P_FMI3] ? PTR(get3_f, p[P_GET])(component, vr, n, values, n) : PTR(get2_f, p[P_GET])(component, vr, n, values);
}

/* DoStep from *time by h (the trail written first, as FmuInstance.step writes Trail); *time
 * advances only on success */
static int do_step(const int64_t* p, double* time, double h, const int64_t* trail) {
    void* component = PTR(void*, p[P_COMPONENT]);
    int status;
    if (trail) {
        *PTR(int*, trail[0]) = (int)p[P_TRAIL];
        *PTR(int*, trail[1]) = 2;  /* Trail.CALLS: doStep */
        *PTR(double*, trail[2]) = *time;
    }
    if (p[P_FMI3]) {
        bool event = false, terminate = false, early = false;
        double last = 0.0;
        status = PTR(step3_f, p[P_STEP])(component, *time, h, true, &event, &terminate, &early, &last);
    } else {
        status = PTR(step2_f, p[P_STEP])(component, *time, h, 1);
    }
    if (status <= 1) *time += h;
    return status;
}

/* exchange(plan, n, times, signals, width, torque, stiffness, damping, rate, h, linearise, trail, rows)
 * -> finite, or (instance, call, status) for a call that failed.  plan: n x P_WIDTH int64; times:
 * each instance's time (advanced by h); signals: the flat (role, joint) table, ``width`` joints a
 * row, each instance's inputs are gathered from; rows: None, or a tuple of float64 arrays of
 * ``width`` copied into the table's first rows before that (the master's live signals: the
 * reference, the plant's angles and rates, as drives.py's Python path assigns them); torque,
 * stiffness, damping, rate (the torque's drift over the step, (tau after - tau before) / h): per
 * joint; trail: 0 or the address of three addresses (index int, call int, time double) written
 * before each DoStep, as FmuInstance.step writes Trail.  finite: whether every torque read is
 * finite (the master's check, here where the torques are written). */
static PyObject* exchange(PyObject* self, PyObject* const* args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 13) {
        PyErr_SetString(PyExc_TypeError, "exchange takes 13 arguments");
        return NULL;
    }
    const int64_t* plan = PyLong_AsVoidPtr(args[0]);
    const Py_ssize_t n = PyLong_AsSsize_t(args[1]);
    double* times = PyLong_AsVoidPtr(args[2]);
    double* signals = PyLong_AsVoidPtr(args[3]);
    const Py_ssize_t width = PyLong_AsSsize_t(args[4]);
    double* torque = PyLong_AsVoidPtr(args[5]);
    double* stiffness = PyLong_AsVoidPtr(args[6]);
    double* damping = PyLong_AsVoidPtr(args[7]);
    double* rate = PyLong_AsVoidPtr(args[8]);
    const double h = PyFloat_AsDouble(args[9]);
    const int linearise = PyObject_IsTrue(args[10]);
    const int64_t* trail = PyLong_AsVoidPtr(args[11]);
    PyObject* rows = args[12];
    if (PyErr_Occurred()) return NULL;
    if (rows != Py_None) {
        if (!PyTuple_Check(rows)) {
            PyErr_SetString(PyExc_TypeError, "exchange: rows is not a tuple");
            return NULL;
        }
        for (Py_ssize_t r = 0; r < PyTuple_GET_SIZE(rows); r++) {
            Py_buffer view;
            if (PyObject_GetBuffer(PyTuple_GET_ITEM(rows, r), &view, PyBUF_C_CONTIGUOUS) < 0) return NULL;
            if (view.itemsize != (Py_ssize_t)sizeof(double) || view.len != width * (Py_ssize_t)sizeof(double)) {
                PyBuffer_Release(&view);
                PyErr_Format(PyExc_ValueError, "exchange: row %zd is not %zd float64", r, width);
                return NULL;
            }
            memcpy(signals + r * width, view.buf, (size_t)view.len);
            PyBuffer_Release(&view);
        }
    }
    int finite = 1;

    for (Py_ssize_t i = 0; i < n; i++) {
        const int64_t* p = plan + i * P_WIDTH;
        const size_t n_in = (size_t)p[P_N_IN];
        const uint32_t* in_vr = PTR(const uint32_t*, p[P_IN_VR]);
        const uint32_t* out_vr = PTR(const uint32_t*, p[P_OUT_VR]);
        const int64_t* sources = PTR(const int64_t*, p[P_SOURCES]);
        double* in_values = PTR(double*, p[P_IN_VALUES]);
        const double* out_values = PTR(const double*, p[P_OUT_VALUES]);
        int status;

        for (size_t k = 0; k < n_in; k++) in_values[k] = signals[sources[k]];
        if ((status = set_inputs(p)) > 1) return Py_BuildValue("(nii)", i, CALL_SET, status);
        if ((status = get_outputs(p)) > 1) return Py_BuildValue("(nii)", i, CALL_GET, status);
        /* per joint of the instance: joint index, its torque's output slot, its theta and omega inputs (-1: none) */
        const int64_t* joints = PTR(const int64_t*, p[P_JOINTS]);
        for (int64_t j = 0; j < p[P_N_JOINTS]; j++) {
            const int64_t* row = joints + 4 * j;
            torque[row[0]] = out_values[row[1]];
            finite = finite && isfinite(torque[row[0]]);
            if (linearise) {
                status = derivative(p, out_vr[row[1]], in_vr[row[2]], &stiffness[row[0]]);
                if (row[3] < 0) damping[row[0]] = 0.0;  /* no rate input (omega left unmapped) */
                else if (status <= 1) status = derivative(p, out_vr[row[1]], in_vr[row[3]], &damping[row[0]]);
                if (status > 1) return Py_BuildValue("(nii)", i, CALL_DERIVATIVE, status);
            }
        }
        if ((status = do_step(p, &times[i], h, trail)) > 1) return Py_BuildValue("(nii)", i, CALL_STEP, status);
        if (linearise) {  /* the FMU stepped first: how its states moved each torque */
            for (int64_t j = 0; j < p[P_N_JOINTS]; j++) {
                const int64_t* row = joints + 4 * j;
                double after;
                if ((status = get_one(p, out_vr[row[1]], &after)) > 1) return Py_BuildValue("(nii)", i, CALL_GET, status);
                rate[row[0]] = (after - torque[row[0]]) / h;
            }
        }
    }
    return PyBool_FromLong(finite);
}

/* series(plan, inputs, outputs, steps, times, h, trail) -> None or (step, call, status).  One
 * instance (the plan's first row) through ``steps`` communication steps: at step k its inputs are
 * row k of ``inputs`` (steps x n_in), its outputs then read into row k of ``outputs`` (steps x
 * n_out), then DoStep by h -- what a Python loop of set, get and step does, without the loop. */
static PyObject* series(PyObject* self, PyObject* const* args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 7) {
        PyErr_SetString(PyExc_TypeError, "series takes 7 arguments");
        return NULL;
    }
    const int64_t* p = PyLong_AsVoidPtr(args[0]);
    const double* inputs = PyLong_AsVoidPtr(args[1]);
    double* outputs = PyLong_AsVoidPtr(args[2]);
    const Py_ssize_t steps = PyLong_AsSsize_t(args[3]);
    double* time = PyLong_AsVoidPtr(args[4]);
    const double h = PyFloat_AsDouble(args[5]);
    const int64_t* trail = PyLong_AsVoidPtr(args[6]);
    if (PyErr_Occurred()) return NULL;
    const size_t n_in = (size_t)p[P_N_IN], n_out = (size_t)p[P_N_OUT];
    double* in_values = PTR(double*, p[P_IN_VALUES]);
    const double* out_values = PTR(const double*, p[P_OUT_VALUES]);
    for (Py_ssize_t k = 0; k < steps; k++) {
        int status;
        for (size_t i = 0; i < n_in; i++) in_values[i] = inputs[k * n_in + i];
        if ((status = set_inputs(p)) > 1) return Py_BuildValue("(nii)", k, CALL_SET, status);
        if ((status = get_outputs(p)) > 1) return Py_BuildValue("(nii)", k, CALL_GET, status);
        for (size_t j = 0; j < n_out; j++) outputs[k * n_out + j] = out_values[j];
        if ((status = do_step(p, time, h, trail)) > 1) return Py_BuildValue("(nii)", k, CALL_STEP, status);
    }
    Py_RETURN_NONE;
}

static PyMethodDef methods[] = {
    {"exchange", (PyCFunction)(void (*)(void))exchange, METH_FASTCALL,
     "One communication point of the planned instances (see cosim/fmi/batch.py)."},
    {"series", (PyCFunction)(void (*)(void))series, METH_FASTCALL,
     "One instance through a series of communication steps (see cosim/fmi/batch.py)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_batch", NULL, -1, methods, NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__batch(void) { return PyModule_Create(&module); }
