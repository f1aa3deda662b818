"""MuJoCo's C library called from numba: ``mj_step`` inside the compiled action.

The ``mujoco`` wheel ships its C library (``libmujoco.so.*``, ``libmujoco.*.dylib`` or
``mujoco.dll``) next to the Python bindings, which load it. Its ``mj_step(const mjModel*,
mjData*)`` is registered here with LLVM by name (``llvmlite.binding.add_symbol``), so numba
calls it like any C function, without the GIL and without a Python frame per step; the
compiled code refers to the symbol by name, so numba's on-disk cache keeps working (a
ctypes function object as a global would refuse it).

The pointers are ``MjModel._address`` and ``MjData._address`` (and the addresses of
``MjData``'s ``ctrl``, ``act`` and ``sensordata`` arrays), plain integers. They are valid only
while those Python objects live: whoever holds an :class:`ArmPointers` must also hold the
``MjModel`` and ``MjData`` it was made from (it keeps references to them itself), and rebuild it
for a copy. ``mj_step`` from C does what ``mujoco.mj_step`` does
(the Python function is a thin wrapper of the same symbol): bit-identical states, the same
warnings in ``MjData.warning`` and the same reset of a diverging simulation.

One thing differs: a MuJoCo *error* (``mju_error``: an arena overflow, say, not a warning)
raised inside the compiled call cannot become a Python exception there. The bindings' error
handler would unwind through numba's frames. The models this project builds never raise one
(their arena is sized by MuJoCo's compiler and the contact-free plant allocates nothing per
step); a custom MJCF that does should run the Python path (``RehabArmEnv(physics="python")``).
"""

from __future__ import annotations

import ctypes
import glob
import os
import sys
from typing import Any

import llvmlite.binding as llvm
import mujoco
import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

#: Columns of an arm's pointer row (:attr:`ArmPointers.table`): MjModel*, MjData*, and
#: MjData's ctrl, act and sensordata arrays (double*).
PTR_MODEL, PTR_DATA, PTR_CTRL, PTR_ACT, PTR_SENSOR = 0, 1, 2, 3, 4
N_PTR = 5


def library_path() -> str:
    """The MuJoCo C library that the ``mujoco`` wheel loaded (the one its bindings call)."""
    folder = os.path.dirname(mujoco.__file__)
    pattern = {"win32": "mujoco*.dll", "darwin": "libmujoco*.dylib"}.get(sys.platform, "libmujoco.so*")
    found = sorted(glob.glob(os.path.join(folder, pattern)))
    if not found:
        raise RuntimeError(
            f"MuJoCo's C library ({pattern}) is not in {folder}; the compiled physics needs the "
            "library of the mujoco wheel: reinstall mujoco, or run RehabArmEnv(physics='python')"
        )
    return found[0]


_LIB = ctypes.CDLL(library_path())  # the library the bindings already loaded: the same symbols
for _name in ("mj_step", "mj_checkPos", "mj_checkVel", "mj_forwardSkip", "mj_checkAcc", "mj_implicit"):
    llvm.add_symbol(_name, ctypes.cast(getattr(_LIB, _name), ctypes.c_void_p).value)
_MD = types.void(types.voidptr, types.voidptr)  # void f(const mjModel* m, mjData* d)
#: ``void mj_step(const mjModel* m, mjData* d)``, callable from numba.
c_mj_step = types.ExternalFunction("mj_step", _MD)
#: The pieces of ``mj_step`` that :func:`step_physics` calls itself on its substeps without
#: sensors (``mj_forwardSkip(m, d, skipstage, skipsensor)``).
c_mj_checkPos = types.ExternalFunction("mj_checkPos", _MD)
c_mj_checkVel = types.ExternalFunction("mj_checkVel", _MD)
c_mj_forwardSkip: Any = types.ExternalFunction(
    "mj_forwardSkip", types.void(types.voidptr, types.voidptr, types.intc, types.intc)
)
c_mj_checkAcc = types.ExternalFunction("mj_checkAcc", _MD)
c_mj_implicit = types.ExternalFunction("mj_implicit", _MD)


def _as_pointer(typingctx: Any, address: Any) -> Any:
    """An integer address as a ``void*`` (numba intrinsic)."""
    sig = types.voidptr(types.intp)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        return builder.inttoptr(args[0], cgutils.voidptr_t)

    return sig, codegen


as_pointer: Any = intrinsic(_as_pointer)


@numba.njit(cache=True, nogil=True)
def mj_step_n(model: int, data: int, n: int) -> None:
    """``n`` calls of ``mj_step`` on the model and data at these addresses: MuJoCo's own
    physics, sensors on every step (what ``experiments/benchmarks/bench.py`` times as raw
    compiled physics). The env steps with :func:`step_physics` instead."""
    m, d = as_pointer(model), as_pointer(data)
    for _ in range(n):
        c_mj_step(m, d)


@numba.njit(cache=True, nogil=True)
def doubles(address: int, n: int) -> Any:
    """The ``n`` doubles at ``address`` as a numpy array (a view: writes go to that memory)."""
    return numba.carray(as_pointer(address), (n,), np.float64)


# ------------------------------------------------------------------ substeps without sensors
# MuJoCo 4.0.1's mj_step (engine_forward.c; read in the library's own machine code, as the
# source snapshot at hand is 3.12.0, whose mj_step is the same but for the discrete integrator):
#   TM_START; mj_checkPos; mj_checkVel; mj_forwardSkip(m, d, mjSTAGE_NONE, 0); mj_checkAcc;
#   if (mjENABLED(mjENBL_FWDINV)) mj_compareFwdInv;
#   switch (integrator) {EULER: mj_Euler; RK4: mj_RungeKutta(4); IMPLICIT(FAST): mj_implicit;
#                         DISCRETE: mj_ipc or advance};
#   TM_END(mjTIMER_STEP)
# A substep without sensors is that with skipsensor = 1 (mj_forwardSkip then skips
# mj_sensorPos, mj_sensorVel and mj_sensorAcc and nothing else), for the implicit integrators
# only. The sensors write sensordata, the energy (recomputed by every forward) and the lazy
# cacc / cfrc_int / cfrc_ext (flg_rnepost, reset by every forward with sensors): the next
# mj_step reads none of them, so the last substep (a whole mj_step) leaves every mjData field
# as n calls of mj_step do, timers' durations aside. What would read them is refused: sensor
# histories (mj_advance copies sensordata into them), plugins (sensor plugins keep state), a
# user-sensor callback, forward-inverse comparison, and the other integrators.

#: The release whose mj_step the substep above follows (``mujoco.mj_version()``) and whose
#: struct offsets these are (its include/mujoco/mjmodel.h and mjdata.h; checked at import).
SKIP_VERSION = 4000001
_M_NPLUGIN, _M_NHISTORY = 0x238, 0x2F8  # mjModel's mjtSize fields nplugin and nhistory
_M_INTEGRATOR, _M_ENABLEFLAGS = 0x410, 0x434  # mjModel.opt.integrator and .enableflags (int)
_D_TIMER_STEP = 0x27240  # mjData.timer[mjTIMER_STEP]: double duration, then int number
_D_QPOS = 0x273B0  # mjData.qpos (double*): checked at import only
_IMPLICIT = int(mujoco.mjtIntegrator.mjINT_IMPLICIT)
_IMPLICITFAST = int(mujoco.mjtIntegrator.mjINT_IMPLICITFAST)
_FWDINV = int(mujoco.mjtEnableBit.mjENBL_FWDINV)

#: The process's answers the compiled code reads at run time (a C array registered with LLVM
#: by name, so the on-disk cache stays valid for another library): whether the offsets above
#: hold for the loaded library, and the addresses of its callbacks ``mjcb_time`` and ``mjcb_sensor``.
LAYOUT_OK, LAYOUT_CB_TIME, LAYOUT_CB_SENSOR = 0, 1, 2
N_LAYOUT = 3
_LAYOUT_SYMBOL = "rehab_mjc_layout"
_LAYOUT = (ctypes.c_int64 * N_LAYOUT)()
llvm.add_symbol(_LAYOUT_SYMBOL, ctypes.addressof(_LAYOUT))


def _layout_address(typingctx: Any) -> Any:
    """The address of the registered layout array (numba intrinsic)."""
    sig = types.intp()

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        try:
            gv = builder.module.get_global(_LAYOUT_SYMBOL)
        except KeyError:
            gv = ir.GlobalVariable(builder.module, ir.ArrayType(ir.IntType(64), N_LAYOUT), _LAYOUT_SYMBOL)
            gv.linkage = "external"
        return builder.ptrtoint(gv, context.get_value_type(types.intp))

    return sig, codegen


layout_address: Any = intrinsic(_layout_address)


def _call_double(typingctx: Any, function: Any) -> Any:
    """Call the C function ``double f(void)`` at this address (numba intrinsic)."""
    sig = types.float64(types.intp)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        pointer = builder.inttoptr(args[0], ir.FunctionType(ir.DoubleType(), []).as_pointer())
        return builder.call(pointer, [])

    return sig, codegen


call_double: Any = intrinsic(_call_double)


def _offsets_hold() -> bool:
    """Whether the loaded library is :data:`SKIP_VERSION` and its structs have the offsets
    above: read through them on a probe model with a sensor history, against the bindings."""
    if mujoco.mj_version() != SKIP_VERSION:
        return False
    model = mujoco.MjModel.from_xml_string(_PROBE_XML)
    data = mujoco.MjData(model)

    def at(base: int, offset: int, ctype: Any) -> Any:
        return ctype.from_address(base + offset).value

    ok = at(model._address, _M_NHISTORY, ctypes.c_int64) == model.nhistory > 0
    ok &= at(model._address, _M_NPLUGIN, ctypes.c_int64) == model.nplugin
    for integrator, flags in ((0, 0b101), (1, 0b10), (_IMPLICIT, 0), (_IMPLICITFAST, 0b1101)):
        model.opt.integrator, model.opt.enableflags = integrator, flags
        ok &= at(model._address, _M_INTEGRATOR, ctypes.c_int) == integrator
        ok &= at(model._address, _M_ENABLEFLAGS, ctypes.c_int) == flags
    model.opt.enableflags = 0
    mujoco.mj_step(model, data, nstep=3)
    timer = data.timer[mujoco.mjtTimer.mjTIMER_STEP]
    ok &= at(data._address, _D_TIMER_STEP + 8, ctypes.c_int) == timer.number == 3
    ok &= at(data._address, _D_TIMER_STEP, ctypes.c_double) == timer.duration
    ok &= at(data._address, _D_QPOS, ctypes.c_int64) == data.qpos.ctypes.data
    return bool(ok)


_PROBE_XML = """<mujoco><worldbody><body><joint name="j"/><geom size=".1" mass="1"/></body></worldbody>
<sensor><jointpos joint="j" nsample="3"/></sensor></mujoco>"""
_LAYOUT[LAYOUT_OK] = int(_offsets_hold())
_LAYOUT[LAYOUT_CB_TIME] = ctypes.addressof(ctypes.c_void_p.in_dll(_LIB, "mjcb_time"))
_LAYOUT[LAYOUT_CB_SENSOR] = ctypes.addressof(ctypes.c_void_p.in_dll(_LIB, "mjcb_sensor"))


@numba.njit(cache=True, nogil=True)
def _int32_at(address: int) -> int:
    return numba.carray(as_pointer(address), (1,), np.int32)[0]


@numba.njit(cache=True, nogil=True)
def _int64_at(address: int) -> int:
    return numba.carray(as_pointer(address), (1,), np.int64)[0]


@numba.njit(cache=True, nogil=True)
def _layout() -> Any:
    return numba.carray(as_pointer(layout_address()), (N_LAYOUT,), np.int64)


@numba.njit(cache=True, nogil=True)
def _clock() -> float:
    """``mjcb_time ? mjcb_time() : 0``: MuJoCo's TM_START and TM_END (the bindings set it)."""
    callback = _int64_at(_layout()[LAYOUT_CB_TIME])
    return call_double(callback) if callback != 0 else 0.0


@numba.njit(cache=True, nogil=True)
def skips_sensors(model: int) -> bool:
    """Whether :func:`step_physics` may skip the sensors on the model at this address: the
    library's offsets checked, no user-sensor callback set, an implicit integrator,
    no forward-inverse comparison, sensor history or plugin (read now, not cached)."""
    layout = _layout()
    if layout[LAYOUT_OK] == 0 or _int64_at(layout[LAYOUT_CB_SENSOR]) != 0:
        return False  # (the callback's address read from the library's global, now)
    integrator = _int32_at(model + _M_INTEGRATOR)
    return (
        (integrator == _IMPLICIT or integrator == _IMPLICITFAST)
        and _int32_at(model + _M_ENABLEFLAGS) & _FWDINV == 0
        and _int64_at(model + _M_NHISTORY) == 0
        and _int64_at(model + _M_NPLUGIN) == 0
    )


@numba.njit(cache=True, nogil=True)
def _step_without_sensors(m: Any, d: Any, data: int) -> None:
    """One ``mj_step`` with ``skipsensor = 1`` (implicit integrators; see above), timed into
    ``timer[mjTIMER_STEP]`` as mj_step's TM_START / TM_END do."""
    start = _clock()
    c_mj_checkPos(m, d)
    c_mj_checkVel(m, d)
    c_mj_forwardSkip(m, d, 0, 1)  # mjSTAGE_NONE, skipsensor
    c_mj_checkAcc(m, d)
    c_mj_implicit(m, d)
    duration = numba.carray(as_pointer(data + _D_TIMER_STEP), (1,), np.float64)
    duration[0] += _clock() - start
    number = numba.carray(as_pointer(data + _D_TIMER_STEP + 8), (1,), np.int32)
    number[0] += 1


@numba.njit(cache=True, nogil=True)
def step_physics(model: int, data: int, n: int) -> None:
    """``n`` physics steps of the model and data at these addresses, with the sensors computed
    on the last only: the state (qpos, qvel, act, warmstart, time, warnings, ...) and the
    sensordata after it equal ``n`` calls of ``mj_step`` bit for bit, about 12% less time per
    skipped step. The env (``rehab_env.hotpath``) steps with this, as it reads sensordata only
    after its ``n_sub`` substeps; the model is not changed (the batch's arms share models
    across threads). Where :func:`skips_sensors` says no, it is :func:`mj_step_n`."""
    m, d = as_pointer(model), as_pointer(data)
    skipped = n - 1 if n > 1 and skips_sensors(model) else 0
    for _ in range(skipped):
        _step_without_sensors(m, d, data)
    for _ in range(n - skipped):
        c_mj_step(m, d)


class ArmPointers:
    """The addresses the compiled action uses for N arms, and the objects that own them.

    ``table`` is (N, :data:`N_PTR`) int64, columns ``PTR_*``; the object keeps every arm's
    ``MjModel`` and ``MjData`` alive as long as itself (no use after free); ``dims`` is
    (nu, na, nsensordata), the same for every arm. Never copy or
    pickle one (a copy's addresses would be the original's): rebuild it from the copy's
    own structures.
    """

    def __init__(self, arms: list[tuple[mujoco.MjModel, mujoco.MjData]]) -> None:
        for m, d in arms:
            _check_sizes(m, d)
        dims = {(m.nu, m.na, m.nsensordata) for m, _ in arms}
        if len(dims) != 1:
            raise ValueError(f"the arms' models differ in size (nu, na, nsensordata): {dims}")
        self.dims: tuple[int, int, int] = dims.pop()
        self.table = np.zeros((len(arms), N_PTR), dtype=np.int64)
        self._owners: list[tuple[mujoco.MjModel, mujoco.MjData]] = []
        for i, (m, d) in enumerate(arms):
            self._owners.append((m, d))
            self.table[i, PTR_MODEL], self.table[i, PTR_DATA] = m._address, d._address
            self.table[i, PTR_CTRL] = d.ctrl.ctypes.data
            self.table[i, PTR_ACT] = d.act.ctypes.data
            self.table[i, PTR_SENSOR] = d.sensordata.ctypes.data

    def set_model(self, i: int, model: mujoco.MjModel) -> None:
        """Arm ``i`` is stepped on ``model`` from now on (the same sizes; the batch's shared
        model of a hand mass), which this object then keeps alive."""
        _check_sizes(model, self._owners[i][1])
        self._owners[i] = (model, self._owners[i][1])
        self.table[i, PTR_MODEL] = model._address

    def __reduce__(self) -> Any:
        raise TypeError("ArmPointers holds raw addresses: rebuild it from the copy's MjModel and MjData")


_SIZE_NAMES: tuple[str, ...] = ()


def model_sizes(model: mujoco.MjModel) -> tuple[int, ...]:
    """Every size of ``model`` (its integer fields ``n*``: nq, nv, nu, nbody, nsensordata...)."""
    global _SIZE_NAMES
    if not _SIZE_NAMES:  # found once, from the first model, and bound whole (two threads agree)
        _SIZE_NAMES = tuple(k for k in dir(model) if k.startswith("n") and type(getattr(model, k)) is int)
    return tuple(getattr(model, k) for k in _SIZE_NAMES)


def _check_sizes(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    """Refuse stepping ``data`` on a model of other sizes than the model it was made for (C
    would write past its arrays)."""
    if model_sizes(model) != model_sizes(data.model):
        differ = [k for k, a, b in zip(_SIZE_NAMES, model_sizes(model), model_sizes(data.model), strict=True)
                  if a != b]  # fmt: skip
        raise ValueError(f"the model and the MjData's own model differ in size (sizes {differ})")


@numba.njit(cache=True, nogil=True)
def replay_controls(model: int, data: int, ctrl: int, controls: Any, n_sub: int) -> None:
    """For each row of ``controls`` (K, nu): write it into the MjData's ``ctrl`` (at address
    ``ctrl``) and call ``mj_step`` ``n_sub`` times; the physics of a recorded episode, open loop."""
    c = doubles(ctrl, controls.shape[1])
    m, d = as_pointer(model), as_pointer(data)
    for k in range(controls.shape[0]):
        for a in range(controls.shape[1]):
            c[a] = controls[k, a]
        for _ in range(n_sub):
            c_mj_step(m, d)
