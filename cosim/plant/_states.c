/* The plant's observation at every physics step, in one call from Python.
 *
 * BipedPlant.observe reads PyBullet's getJointStates: a tuple with, per joint, a tuple (position,
 * rate, reaction forces, applied torque).  Taking those floats into numpy from Python costs about
 * 2 us a step (two list comprehensions, three arrays, a finiteness check), as much as a tenth of
 * a physics step of the walk; here the same floats are copied into one array the caller owns.
 * The values are PyBullet's own doubles, unchanged, so the state is bit for bit the Python path's
 * (tests/test_plant.py compares the two, COSIM_NO_BATCH=1 turning this path off).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>

/* joint_states(states, out) -> finite
 * states: getJointStates' tuple of n tuples; out: 3 n float64, written as positions | rates |
 * applied torques.  Returns whether every position and rate is finite. */
static PyObject* joint_states(PyObject* self, PyObject* const* args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 2) {
        PyErr_SetString(PyExc_TypeError, "joint_states takes 2 arguments");
        return NULL;
    }
    PyObject* states = args[0];
    if (!PyTuple_Check(states)) {
        PyErr_SetString(PyExc_TypeError, "joint_states: states is not a tuple");
        return NULL;
    }
    const Py_ssize_t n = PyTuple_GET_SIZE(states);
    Py_buffer view;
    if (PyObject_GetBuffer(args[1], &view, PyBUF_C_CONTIGUOUS | PyBUF_WRITABLE) < 0) return NULL;
    if (view.itemsize != (Py_ssize_t)sizeof(double) || view.len != 3 * n * (Py_ssize_t)sizeof(double)) {
        PyBuffer_Release(&view);
        PyErr_Format(PyExc_ValueError, "joint_states: out is not 3 x %zd float64", n);
        return NULL;
    }
    double* out = view.buf;
    int finite = 1;
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject* s = PyTuple_GET_ITEM(states, i);
        if (!PyTuple_Check(s) || PyTuple_GET_SIZE(s) < 4) {
            PyBuffer_Release(&view);
            PyErr_Format(PyExc_TypeError, "joint_states: state %zd is not a joint state tuple", i);
            return NULL;
        }
        const double position = PyFloat_AsDouble(PyTuple_GET_ITEM(s, 0));
        const double rate = PyFloat_AsDouble(PyTuple_GET_ITEM(s, 1));
        const double applied = PyFloat_AsDouble(PyTuple_GET_ITEM(s, 3));
        if (PyErr_Occurred()) {
            PyBuffer_Release(&view);
            return NULL;
        }
        out[i] = position;
        out[n + i] = rate;
        out[2 * n + i] = applied;
        finite = finite && isfinite(position) && isfinite(rate);
    }
    PyBuffer_Release(&view);
    return PyBool_FromLong(finite);
}

static PyMethodDef methods[] = {
    {"joint_states", (PyCFunction)(void (*)(void))joint_states, METH_FASTCALL,
     "PyBullet's joint states copied into one float64 array: positions, rates, applied torques."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_states", NULL, -1, methods, NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__states(void) { return PyModule_Create(&module); }
