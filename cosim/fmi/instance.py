"""One FMU instance on FMPy's low-level API, as thin as the master needs: reset, step, outputs.

Co-Simulation FMUs are stepped with their own ``doStep``.  Model Exchange FMUs are integrated
here, by classical RK4 over the communication step with the inputs held (the same scheme and
the same substep rule as the Co-Simulation layer of our own FMUs, so that the two kinds give the
same trace).  Inputs and outputs go through preallocated ctypes arrays: one ``SetReal``, one
``DoStep`` and one ``GetReal`` per communication step, no per-step allocation.
"""

from __future__ import annotations

import atexit
import ctypes
import functools
import logging
import math
import shutil
import tempfile
from collections import deque
from pathlib import Path

import numpy as np

from .fmu import FmuInterface, start_values

_EXTRACTED: dict[tuple[Path, str], str] = {}


def _extracted(path: Path, digest: str) -> str:
    """Unzip an FMU once per process and content; instances share the folder (and so the loaded
    binary); an FMU replaced at the same path is unzipped again."""
    import fmpy

    key = (path.resolve(), digest)
    if key not in _EXTRACTED:
        folder = tempfile.mkdtemp(prefix="cosim-fmu-")
        atexit.register(shutil.rmtree, folder, True)
        _EXTRACTED[key] = str(fmpy.extract(str(path), unzipdir=folder))
    return _EXTRACTED[key]


class FmuRunError(RuntimeError):
    """An FMU returned an error or discarded a step; the message carries the FMU's own log."""


class _CallFailed(Exception):
    """An FMI call returned Discard, Error or Fatal (caught where the call is made, and reported
    with the FMU's log as an FmuRunError)."""


def _checked(status: int, function: str) -> None:
    # FMI 2.0 and 3.0 alike: 0 OK, 1 Warning, 2 Discard, 3 Error, 4 Fatal (5 Pending, FMI 2 only)
    if status > 1:
        raise _CallFailed(f"{function} returned status {status}")


class Trail:
    """Where FMU code was last entered: which instance, which call, at what simulation time.  In a
    watched worker (``filter/isolation.py``) it lives in shared memory, so that the parent can
    still read it after FMU code has crashed the worker or hung it.  Writes are a few shared
    scalars per call (an instance's label is written once, when it is instantiated)."""

    CALLS = ("instantiation", "initialisation", "doStep")
    SLOTS, WIDTH = 64, 240

    def __init__(self):
        import multiprocessing as mp

        self._labels = mp.RawArray(ctypes.c_char, self.SLOTS * self.WIDTH)
        self._count = mp.RawValue(ctypes.c_int, 0)
        self._index = mp.RawValue(ctypes.c_int, -1)
        self._call = mp.RawValue(ctypes.c_int, 0)
        self._time = mp.RawValue(ctypes.c_double, 0.0)

    def clear(self) -> None:
        self._count.value, self._index.value = 0, -1

    def register(self, label: str) -> int:
        i = self._count.value % self.SLOTS
        data = label.encode("utf-8", "replace")[:self.WIDTH - 1] + b"\0"
        self._labels[i * self.WIDTH:i * self.WIDTH + len(data)] = data
        self._count.value += 1
        return i

    def at(self, index: int, call: int, time: float) -> None:
        self._index.value, self._call.value, self._time.value = index, call, time

    def describe(self) -> str:
        i = self._index.value
        if i < 0:
            return "no FMU call yet"
        raw = bytes(self._labels[i * self.WIDTH:(i + 1) * self.WIDTH]).split(b"\0", 1)[0].decode("utf-8", "replace")
        return f"{raw}, last call {self.CALLS[self._call.value]} at t = {self._time.value:.6g} s"


TRAIL: Trail | None = None  # set in watched workers only (``record_calls_in``)


def record_calls_in(trail: Trail | None) -> None:
    """Every instance this process makes from now on records its calls in ``trail`` (a watched
    worker's shared memory, which its watcher reads after a crash), or in none."""
    global TRAIL
    TRAIL = trail


class FmuInstance:
    """An instance of ``interface`` with named inputs/outputs and start parameters."""

    def __init__(self, interface: FmuInterface, name: str, inputs: list[str], outputs: list[str],
                 parameters: dict[str, float] | None = None, kind: str = "cs", max_step: float = 1e-3):
        self.interface = interface
        self.name = name
        self.kind = kind
        self.fmi3 = interface.fmi_version == "3.0"
        self.max_step = max_step
        self.identifier = interface.identifier(kind)
        self.input_vars = [interface.variable(n, ("input",), f"input of instance {name}") for n in inputs]
        self.output_vars = [interface.variable(n, ("output", "local", "calculatedParameter"), f"output of instance {name}") for n in outputs]
        self.parameters = start_values(interface, parameters or {}, f"instance {name}")
        self._in_vr = (ctypes.c_uint32 * len(inputs))(*[v.value_reference for v in self.input_vars])
        self._out_vr = (ctypes.c_uint32 * len(outputs))(*[v.value_reference for v in self.output_vars])
        self.input_values = np.zeros(len(inputs))
        self.output_values = np.zeros(len(outputs))
        self._in_ptr = self.input_values.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        self._out_ptr = self.output_values.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        # output(): one value, apart from output_values
        self._one_vr = [(ctypes.c_uint32 * 1)(v.value_reference) for v in self.output_vars]
        self._one = (ctypes.c_double * 1)()
        self._one_ptr = ctypes.cast(self._one, ctypes.POINTER(ctypes.c_double))
        self.log: deque[str] = deque(maxlen=20)
        # the FMU's own messages: one logger per instance, under cosim.fmu (its warnings reach
        # stderr through the CLI's logging, and a simulation's summary.json)
        self.logger = logging.getLogger(f"cosim.fmu.{name}")
        # the instance's time, in an array so that a batch (batch.py) can advance it from C
        self._clock = np.zeros(1)
        self._trail = -1  # this instance's slot in a watched worker's Trail, once instantiated
        self._fmu = None
        self._derivative_calls: dict = {}  # (output, input) -> a call on preallocated arrays

    @property
    def time(self) -> float:
        return float(self._clock[0])

    @property
    def slave(self):
        """FMPy's FMU2Slave / FMU3Slave (or Model Exchange) object of the live instance, None
        before ``reset`` instantiates it and after ``close``: its ``dll`` and ``component`` are what
        a batch of calls from C needs (``fmi/batch.py``)."""
        return self._fmu

    @time.setter
    def time(self, value: float) -> None:
        self._clock[0] = value

    # ---------------------------------------------------------------- life cycle

    def _logger2(self, env, instance, status, category, message):
        self._logged(status, message)

    def _logger3(self, env, status, category, message):
        self._logged(status, message)

    # FMI's status codes (2.0 and 3.0 alike: OK, Warning, Discard, Error, Fatal) as logging's levels
    _LEVELS = {0: logging.DEBUG, 1: logging.WARNING, 2: logging.WARNING, 3: logging.ERROR, 4: logging.ERROR}

    def _logged(self, status, message) -> None:
        text = (message or b"").decode("utf-8", "replace")
        self.log.append(text)
        self.logger.log(self._LEVELS.get(int(status), logging.WARNING), "%s: %s", self.interface.path.name, text)

    def _fail(self, what: str, exc: Exception | None = None, when: str | None = None) -> FmuRunError:
        """``what`` failed ``when`` (default: at the instance's time, which counts the warm-up),
        then the FMU's last log line, or the exception's text."""
        detail = self.log[-1] if self.log else (str(exc) if exc else "no message")
        when = f"at t = {self.time:.6g} s" if when is None else when
        return FmuRunError(f"{self.interface.path} (instance {self.name}): {what} failed {when}: {detail}")

    def _instantiate(self) -> None:
        from fmpy import fmi2, fmi3

        self._derivative_calls.clear()  # they are bound to the instance they were made for

        self._trail = TRAIL.register(f"{self.interface.path} (instance {self.name})") if TRAIL is not None else -1
        if TRAIL is not None:
            TRAIL.at(self._trail, 0, self.time)
        folder = _extracted(self.interface.path, self.interface.sha256)
        common = dict(guid=self.interface.token, unzipDirectory=folder, modelIdentifier=self.identifier,
                      instanceName=self.name)
        try:
            if self.fmi3:
                cls = fmi3.FMU3Slave if self.kind == "cs" else fmi3.FMU3Model
                self._fmu = cls(**common)
                self._fmu.instantiate(logMessage=self._logger3)
            else:
                cls = fmi2.FMU2Slave if self.kind == "cs" else fmi2.FMU2Model
                self._fmu = cls(**common)
                self._callbacks = fmi2.fmi2CallbackFunctions()
                self._callbacks.logger = fmi2.fmi2CallbackLoggerTYPE(self._logger2)
                self._callbacks.allocateMemory = fmi2.fmi2CallbackAllocateMemoryTYPE(fmi2.calloc)
                self._callbacks.freeMemory = fmi2.fmi2CallbackFreeMemoryTYPE(fmi2.free)
                self._fmu.instantiate(callbacks=self._callbacks)
        except Exception as exc:  # noqa: BLE001  (fmpy raises plain Exceptions)
            self._fmu = None  # no instance: nothing to terminate or free (a NULL component)
            raise self._fail("instantiation", exc) from None
        # The calls of every communication step go straight to the binary's C functions (FMPy has
        # given them their argument types): FMPy's wrapper around each call, for its optional
        # call logger and its status check, cost 1.5 us a call, a third of a DC joint's exchange.
        # The status check stays (here, below).
        f, component = self._fmu, self._fmu.component
        if self.fmi3:
            set_c, get_c = f.dll.fmi3SetFloat64, f.dll.fmi3GetFloat64
            self._set = lambda vr, n, v: _checked(set_c(component, vr, n, v, n), "fmi3SetFloat64")
            self._get = lambda vr, n, v: _checked(get_c(component, vr, n, v, n), "fmi3GetFloat64")
        else:
            set_c, get_c = f.dll.fmi2SetReal, f.dll.fmi2GetReal
            self._set = lambda vr, n, v: _checked(set_c(component, vr, n, v), "fmi2SetReal")
            self._get = lambda vr, n, v: _checked(get_c(component, vr, n, v), "fmi2GetReal")
        if self.kind == "cs":
            if self.fmi3:
                flags = [ctypes.c_bool() for _ in range(3)]
                last = ctypes.c_double()
                refs = [ctypes.byref(x) for x in flags] + [ctypes.byref(last)]
                step_c = f.dll.fmi3DoStep
                self._do_step = lambda t, h: _checked(step_c(component, t, h, True, *refs), "fmi3DoStep")
            else:
                step_c = f.dll.fmi2DoStep
                self._do_step = lambda t, h: _checked(step_c(component, t, h, True), "fmi2DoStep")

    def reset(self, start_time: float = 0.0) -> None:
        """Instantiate (first call) or reset, set the start parameters, initialise at ``start_time``."""
        try:
            if self._fmu is None:
                self._instantiate()
            else:
                self._fmu.reset()
            f = self._fmu
            if TRAIL is not None:
                TRAIL.at(self._trail, 1, start_time)
            for name, (var, value) in self.parameters.items():
                if var.is_real:
                    (f.setFloat64 if self.fmi3 else f.setReal)([var.value_reference], [value])
                else:
                    (f.setInt32 if self.fmi3 else f.setInteger)([var.value_reference], [int(value)])
            if self.logger.isEnabledFor(logging.DEBUG):  # --fmu-logging: the FMU's own debug messages too
                f.setDebugLogging(True, [])
            if self.fmi3:
                f.enterInitializationMode(startTime=start_time)
            else:
                f.setupExperiment(startTime=start_time)
                f.enterInitializationMode()
            self._set(self._in_vr, len(self.input_vars), self._in_ptr)
            f.exitInitializationMode()
            if self.kind == "me":
                if self.fmi3:
                    f.updateDiscreteStates()
                else:
                    f.newDiscreteStates()
                f.enterContinuousTimeMode()
                self._nx = self.interface.number_of_states
                self._x = np.zeros(self._nx)
                self._dx = np.zeros(self._nx)
                self._x_ptr = self._x.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
                self._dx_ptr = self._dx.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
                getter = f.fmi3GetContinuousStates if self.fmi3 else f.fmi2GetContinuousStates
                getter(f.component, self._x_ptr, self._nx)
        except FmuRunError:
            raise
        except Exception as exc:  # noqa: BLE001
            raise self._fail("initialisation", exc) from None
        self.time = start_time

    # ---------------------------------------------------------------- stepping

    def set_inputs(self) -> None:
        """Hand ``input_values`` to the FMU (outputs read next see them: direct feed-through)."""
        try:
            self._set(self._in_vr, len(self.input_vars), self._in_ptr)
        except Exception as exc:  # noqa: BLE001
            raise self._fail("setting the inputs", exc) from None

    def step(self, h: float, push_inputs: bool = True, what: str | None = None) -> None:
        """Advance by ``h`` with the current ``input_values`` held over the step.  A failure is
        "the step failed at t"; with ``what`` (a step that is part of something longer, as
        ``step_held``'s), ``what`` failed with the step's span."""
        if TRAIL is not None:
            TRAIL.at(self._trail, 2, self.time)
        try:
            if push_inputs:
                self._set(self._in_vr, len(self.input_vars), self._in_ptr)
            if self.kind == "cs":
                self._do_step(self.time, h)
            else:
                self._integrate(h)
        except Exception as exc:  # noqa: BLE001  (FMICallException, or a ctypes error)
            if what is None:
                raise self._fail("the step", exc) from None
            raise self._fail(what, exc, f"(a step from t = {self.time:.6g} s to {self.time + h:.6g} s)") from None
        self.time += h

    def step_held(self, steps: int, h: float, what: str = "the held step") -> None:
        """Advance ``steps`` communication steps of ``h`` with the current ``input_values`` held
        throughout: in one step where the FMU can vary its step size (our FMUs' RK4 then takes
        the same substeps as ``steps`` steps of ``h`` would, cs_max_step being at most h) or is
        integrated here (Model Exchange), else step by step.  A failure is ``what`` failed, with
        the step's span (the FMU's own message names its time)."""
        self.set_inputs()
        if self.kind == "me" or self.variable_steps:
            self.step(steps * h, push_inputs=False, what=what)
        else:
            for _ in range(steps):
                self.step(h, push_inputs=False, what=what)

    def _derivatives(self, t: float, x: np.ndarray) -> np.ndarray:
        f = self._fmu
        if self.fmi3:
            f.fmi3SetTime(f.component, t)
            f.fmi3SetContinuousStates(f.component, x.ctypes.data_as(ctypes.POINTER(ctypes.c_double)), self._nx)
            f.fmi3GetContinuousStateDerivatives(f.component, self._dx_ptr, self._nx)
        else:
            f.fmi2SetTime(f.component, t)
            f.fmi2SetContinuousStates(f.component, x.ctypes.data_as(ctypes.POINTER(ctypes.c_double)), self._nx)
            f.fmi2GetDerivatives(f.component, self._dx_ptr, self._nx)
        return self._dx.copy()

    def _integrate(self, h: float) -> None:
        f = self._fmu
        if self._nx == 0:  # nothing to integrate, but the step is accepted (a delay's history grows)
            (f.fmi3SetTime if self.fmi3 else f.fmi2SetTime)(f.component, self.time + h)
            f.completedIntegratorStep()
            return
        n = max(1, math.ceil(h / self.max_step - 1e-9))
        dt = h / n
        t, x = self.time, self._x
        for _ in range(n):
            k1 = self._derivatives(t, x)
            k2 = self._derivatives(t + dt / 2, x + dt / 2 * k1)
            k3 = self._derivatives(t + dt / 2, x + dt / 2 * k2)
            k4 = self._derivatives(t + dt, x + dt * k3)
            x += dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            t += dt
        if not np.all(np.isfinite(x)):
            raise FmuRunError(f"{self.interface.path} (instance {self.name}): states not finite at t = {t:.6g} s")
        (f.fmi3SetTime if self.fmi3 else f.fmi2SetTime)(f.component, t)
        setter = f.fmi3SetContinuousStates if self.fmi3 else f.fmi2SetContinuousStates
        setter(f.component, self._x_ptr, self._nx)
        completed = f.completedIntegratorStep()
        if completed and (completed[0] if isinstance(completed, tuple) else False):
            raise FmuRunError(f"{self.interface.path} (instance {self.name}): asks for an event at t = {t:.6g} s, "
                              "which the cosim master does not handle")

    @functools.cached_property
    def variable_steps(self) -> bool:
        """Whether the Co-Simulation FMU may be stepped by communication steps of any length."""
        cs = self.interface.model_description.coSimulation
        return bool(cs is not None and getattr(cs, "canHandleVariableCommunicationStepSize", False))

    @functools.cached_property
    def provides_derivatives(self) -> bool:
        return self.kind in self.interface.derivatives

    def derivative(self, output_index: int, input_index: int) -> float:
        """d output / d input (indices into this instance's outputs and inputs) at the inputs set
        now, one FMI call on preallocated arrays (the master asks for it at every communication
        point); a central difference where the FMU provides no directional derivatives."""
        if not self.provides_derivatives:
            return self._central_difference(output_index, input_index)
        key = (output_index, input_index)
        call = self._derivative_calls.get(key)
        if call is None:
            f, component = self._fmu, self._fmu.component
            unknown = (ctypes.c_uint32 * 1)(self.output_vars[output_index].value_reference)
            known = (ctypes.c_uint32 * 1)(self.input_vars[input_index].value_reference)
            seed, out = (ctypes.c_double * 1)(1.0), (ctypes.c_double * 1)()
            if self.fmi3:
                c_call = f.dll.fmi3GetDirectionalDerivative

                def call():
                    _checked(c_call(component, unknown, 1, known, 1, seed, 1, out, 1), "fmi3GetDirectionalDerivative")
                    return out[0]
            else:
                c_call = f.dll.fmi2GetDirectionalDerivative

                def call():
                    _checked(c_call(component, unknown, 1, known, 1, seed, out), "fmi2GetDirectionalDerivative")
                    return out[0]
            self._derivative_calls[key] = call
        try:
            return call()
        except Exception as exc:  # noqa: BLE001
            raise self._fail("the directional derivative", exc) from None

    def _central_difference(self, output_index: int, input_index: int, delta: float = 1e-6) -> float:
        """d output / d input by a central difference of the outputs (the input restored)."""
        value = float(self.input_values[input_index])
        sides = []
        try:
            for x in (value + delta, value - delta):
                self.input_values[input_index] = x
                self.set_inputs()
                sides.append(float(self.outputs()[output_index]))
        finally:
            self.input_values[input_index] = value
            self.set_inputs()
        return (sides[0] - sides[1]) / (2 * delta)

    def output(self, index: int) -> float:
        """One output now (``index`` into this instance's outputs), read without touching
        ``output_values`` (what observers see of the communication point)."""
        try:
            self._get(self._one_vr[index], 1, self._one_ptr)
        except Exception as exc:  # noqa: BLE001
            raise self._fail("reading the outputs", exc) from None
        return self._one[0]

    def outputs(self) -> np.ndarray:
        """The outputs now, in the order given at construction (a buffer overwritten by the next call)."""
        try:
            self._get(self._out_vr, len(self.output_vars), self._out_ptr)
        except Exception as exc:  # noqa: BLE001
            raise self._fail("reading the outputs", exc) from None
        return self.output_values

    def close(self) -> None:
        if self._fmu is not None:
            try:
                self._fmu.terminate()
            except Exception:  # noqa: BLE001  (terminating after an error may fail too)
                pass
            self._fmu.freeInstance()
            self._fmu = None
