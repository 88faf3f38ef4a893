"""Several Co-Simulation instances exchanged at a communication point in one call.

At each communication point the master gathers every instance's inputs from one signal table,
sets them, reads the outputs, takes each joint's torque (and, for the implicit coupling, its
dtau/dtheta and dtau/domega), steps the instance and, for the implicit coupling, reads the torque
again for its drift over the step.  Made from Python these are three or more ctypes calls per
instance, about 0.8 us each; ``_batch.c`` makes the same calls, in the same
order and on the same buffers, in one call from Python, so the results are bit for bit the
same (tests/test_batch.py).  The extension is optional: where it was not compiled (no C compiler
when the package was installed) or cannot serve the instances (Model Exchange, which the master
integrates in Python; an FMU without directional derivatives, which gets a central difference),
``InstanceBatch.for_instances`` returns None and the master makes the calls itself.
"""

from __future__ import annotations

import ctypes

import numpy as np

from .. import native
from . import instance as _instance
from .instance import FmuInstance

try:
    from . import _batch
except ImportError:  # not compiled: the master's Python path does the same calls
    _batch = None

# one int64 word each, per instance: the order of _batch.c's enum
PLAN_FIELDS = ("fmi3", "set", "get", "derivative", "step", "component", "n_in", "n_out", "in_vr", "out_vr",
               "sources", "in_values", "out_values", "n_joints", "joints", "trail")
# per call code of _batch.c: what failed (FmuInstance's words) and the FMI 2.0 / 3.0 function
_CALLS = (("setting the inputs", "fmi2SetReal", "fmi3SetFloat64"),
          ("reading the outputs", "fmi2GetReal", "fmi3GetFloat64"),
          ("the directional derivative", "fmi2GetDirectionalDerivative", "fmi3GetDirectionalDerivative"),
          ("the step", "fmi2DoStep", "fmi3DoStep"))


def compiled() -> bool:
    """Whether the C batch was built with the package (``COSIM_NO_BATCH=1`` turns it off)."""
    return _batch is not None and native.enabled()


def _failure(inst: FmuInstance, call: int, status: int):
    """The FmuRunError the Python path raises for the same failed call (the FMU's own log)."""
    what, fmi2, fmi3 = _CALLS[call]
    return inst._fail(what, _instance._CallFailed(f"{fmi3 if inst.fmi3 else fmi2} returned status {status}"))


def _address(function) -> int:
    return ctypes.cast(function, ctypes.c_void_p).value or 0


class InstanceBatch:
    """The plan of one exchange over ``instances`` (instantiated and initialised): instance i's
    inputs are ``signals.ravel()[sources[i]]``; ``joints[i]`` lists, per joint it drives, (joint
    index, torque's output slot, theta's input slot, omega's input slot); torques (and, when
    linearising, stiffness, damping and the torque's drift over the step, read after it) are
    written to the given per-joint arrays.  An instance
    belongs to the batch made last over it: its clock becomes that batch's, and the plan holds
    raw pointers, so a batch must not be called once its instances are closed."""

    def __init__(self, instances: list[FmuInstance], sources: list[np.ndarray], joints: list[list[tuple]],
                 signals: np.ndarray, torque: np.ndarray, stiffness: np.ndarray, damping: np.ndarray,
                 rate: np.ndarray):
        self.instances = instances
        self._keep = [signals, torque, stiffness, damping, rate]  # the buffers the plan points into
        self.times = np.array([i.time for i in instances], dtype=np.float64)
        plan = np.zeros((len(instances), len(PLAN_FIELDS)), dtype=np.int64)
        for row, inst, src, js in zip(plan, instances, sources, joints):
            dll, fmi3 = inst.slave.dll, inst.fmi3
            src = np.ascontiguousarray(src, dtype=np.int64)
            table = np.ascontiguousarray(np.array(js, dtype=np.int64).reshape(-1, 4))
            self._keep += [src, table]
            component = inst.slave.component
            row[:] = [
                int(fmi3),
                _address(dll.fmi3SetFloat64 if fmi3 else dll.fmi2SetReal),
                _address(dll.fmi3GetFloat64 if fmi3 else dll.fmi2GetReal),
                _address(dll.fmi3GetDirectionalDerivative if fmi3 else dll.fmi2GetDirectionalDerivative)
                if inst.provides_derivatives else 0,
                _address(dll.fmi3DoStep if fmi3 else dll.fmi2DoStep),
                component.value if isinstance(component, ctypes.c_void_p) else int(component),
                len(inst.input_vars), len(inst.output_vars),
                ctypes.addressof(inst._in_vr), ctypes.addressof(inst._out_vr),
                src.ctypes.data, inst.input_values.ctypes.data, inst.output_values.ctypes.data,
                len(table), table.ctypes.data, inst._trail,
            ]
        self.plan = plan
        self.can_linearise = all(i.provides_derivatives for i in instances)
        trail = _instance.TRAIL
        if trail is not None:
            self._trail = np.array([ctypes.addressof(trail._index), ctypes.addressof(trail._call),
                                    ctypes.addressof(trail._time)], dtype=np.int64)
            self._trail_address = self._trail.ctypes.data
        else:
            self._trail_address = 0
        # every instance's time is its slot of ``times``: the C call advances them
        for k, inst in enumerate(instances):
            inst._clock = self.times[k:k + 1]
        # the table's row: the joints of a (role, joint) table, or the whole of a flat one
        width = signals.shape[-1] if signals.ndim == 2 else signals.size
        self._args = (plan.ctypes.data, len(instances), self.times.ctypes.data, signals.ctypes.data, width,
                      torque.ctypes.data, stiffness.ctypes.data, damping.ctypes.data, rate.ctypes.data)

    @classmethod
    def for_instances(cls, instances: list[FmuInstance], *args, linearise: bool = False) -> "InstanceBatch | None":
        """A batch if the C extension is there and can serve every instance, else None."""
        if not compiled() or not instances:
            return None
        if any(i.kind != "cs" or i.slave is None for i in instances):
            return None
        if linearise and not all(i.provides_derivatives for i in instances):
            return None
        return cls(instances, *args)

    def exchange(self, h: float, linearise: bool, rows: tuple[np.ndarray, ...] | None = None) -> bool:
        """One communication point of every instance, inputs from the signal table as it is now,
        ``rows`` (float64 arrays of the table's width) first copied into its first rows; whether
        every torque read is finite."""
        result = _batch.exchange(*self._args, h, linearise and self.can_linearise, self._trail_address, rows)
        if result is True or result is False:
            return result
        index, call, status = result
        raise _failure(self.instances[index], call, status)

    def series(self, inputs: np.ndarray, h: float) -> np.ndarray:
        """The first instance through ``len(inputs)`` communication steps of ``h``: at step k its
        inputs are ``inputs[k]``, its outputs are read (row k of the result), then it steps."""
        inputs = np.ascontiguousarray(inputs, dtype=np.float64)
        inst = self.instances[0]
        outputs = np.empty((len(inputs), len(inst.output_vars)))
        failed = _batch.series(self.plan.ctypes.data, inputs.ctypes.data, outputs.ctypes.data, len(inputs),
                               self.times.ctypes.data, h, self._trail_address)
        if failed is not None:
            _, call, status = failed
            raise _failure(inst, call, status)
        return outputs

    @classmethod
    def of_one(cls, inst: FmuInstance) -> "InstanceBatch | None":
        """A batch of one instance for ``series`` (its inputs set from the rows given there)."""
        n = len(inst.input_vars)
        return cls.for_instances([inst], [np.arange(n)], [[]], np.zeros(n), np.zeros(0), np.zeros(0), np.zeros(0),
                                 np.zeros(0))

