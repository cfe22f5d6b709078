"""The compiled control step (``[engine] = "compiled"``): the one module that imports numba.

:mod:`hgcli.core.fused` holds the kernels as plain Python over flat arrays; this module
compiles them with numba (``nopython``, ``error_model="numpy"`` so that a division by zero is
an inf as in numpy, no fast-math) and caches the machine code on disk, so that only the first
run on a machine pays the compilation (some seconds) and later runs load it (a fraction of a
second). The cache is ``$NUMBA_CACHE_DIR`` if set, else ``~/.cache/hgcli/numba`` (under
``$XDG_CACHE_HOME`` if set): never the package's folder, which may be read-only.

Nothing imports this module before a compiled engine is asked for: ``hg --help`` and the numpy
engine never load numba.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import logging
import os
import sys
import threading
import types
from pathlib import Path
from typing import Any

import numpy as np

from hgcli.core import fused
from hgcli.core.control_params import ControlParams
from hgcli.core.snapshot import KinematicsSnapshot

log = logging.getLogger(__name__)

CACHE_ENV = "NUMBA_CACHE_DIR"
_IN_LINE = "HGCLI_COMPILE_IN_LINE"  # set in the child that compiles (_compile_in_child)

_lock = threading.RLock()
_kernels: Kernels | None = None

__all__ = [
    "CACHE_ENV",
    "MeasuredKinematics",
    "TickStep",
    "cache_dir",
    "fused_step",
    "kernels",
    "snapshot",
]


def cache_dir() -> Path:
    """Where the compiled kernels are cached: ``$NUMBA_CACHE_DIR``, else the user's cache."""
    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "hgcli" / "numba"


def _numba() -> Any:
    """numba, imported with the cache directory set before its configuration is read."""
    os.environ.setdefault(CACHE_ENV, str(cache_dir()))
    import numba

    if not numba.config.CACHE_DIR:  # numba was imported before, without the variable
        numba.config.CACHE_DIR = os.environ[CACHE_ENV]
    return numba


class Kernels:
    """The compiled entry points of :mod:`hgcli.core.fused`, each loaded from the disk cache
    when it is first asked for: a run that needs only ``step_flange_kernel`` loads only that
    one. One the cache does not hold is compiled into it first, in a child process
    (:func:`_compile_in_child`: the compilation's heap is not kept by the run's process).

    Each function of ``fused.KERNELS`` is rebuilt over a copy of the module's namespace with
    its calls to the others bound to their compiled versions (the module itself keeps its
    plain Python functions). The entry points are compiled for their signatures, with arrays
    of any layout, so that no call meets a type it was not compiled for.
    """

    def __init__(self) -> None:
        self._numba = _numba()
        self._namespace = dict(vars(fused))
        self._options = {"nogil": True, "error_model": "numpy"}
        for name, _ in fused.KERNELS:  # what the kernels call: compiled into their callers
            self._namespace[name] = self._numba.njit(**self._options)(self._rebuilt(name))
        self._namespace["_fma"] = _llvm_fma()

    def entry_point(self, name: str) -> Any:
        """The machine code's Python entry of the kernel ``name``, called without the
        dispatcher's typing of its arguments (a few hundred ns an argument): for callers that
        pass only float64 arrays of the signature's dimensions, which it does not check."""
        key = "_entry_" + name
        if key not in self.__dict__:
            (overload,) = getattr(self, name).overloads.values()  # compiled for one signature
            self.__dict__[key] = overload.entry_point
        return self.__dict__[key]

    def _rebuilt(self, name: str) -> types.FunctionType:
        f = getattr(fused, name)
        g = types.FunctionType(f.__code__, self._namespace, name, f.__defaults__)
        g.__qualname__, g.__module__ = f.__qualname__, f.__module__
        return g

    def __getattr__(self, name: str) -> Any:
        if name not in fused.ENTRY_POINTS:
            raise AttributeError(name)
        with _lock:
            if name not in self.__dict__:
                signature = dict(fused.KERNELS)[name]
                dispatcher = self._numba.njit(cache=True, **self._options)(self._rebuilt(name))
                if not os.environ.get(_IN_LINE) and not _in_cache(dispatcher, signature):
                    _compile_in_child(name)  # then loaded from the cache below
                from numba.core import typeinfer

                with typeinfer.register_dispatcher(dispatcher):  # as njit(signature) does
                    dispatcher.compile(signature)
                dispatcher.disable_compile()  # as njit(signature): no other types at call time
                self.__dict__[name] = dispatcher
                log.debug("%s ready (cache %s)", name, self._numba.config.CACHE_DIR)
        return self.__dict__[name]


def _llvm_fma() -> Any:
    """``fused._fma`` compiled: LLVM's ``llvm.fma.f64`` (one rounding; the processor's
    instruction where it has one), for the kernels that reproduce numpy's BLAS products."""
    from llvmlite import ir
    from numba.core import types as nbtypes
    from numba.extending import intrinsic

    @intrinsic
    def fma(typingctx: Any, a: Any, b: Any, c: Any) -> Any:
        signature = nbtypes.float64(nbtypes.float64, nbtypes.float64, nbtypes.float64)

        def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
            d = ir.DoubleType()
            f = builder.module.declare_intrinsic("llvm.fma", [d], ir.FunctionType(d, [d, d, d]))
            return builder.call(f, args)

        return signature, codegen

    return fma


def _in_cache(dispatcher: Any, signature: str) -> bool:
    """Whether numba's disk cache holds ``dispatcher`` compiled for ``signature`` on this
    machine, fresh for the source (its index read, nothing loaded); True when it cannot tell
    (the kernel is then compiled here, as numba does)."""
    try:
        cache = dispatcher._cache
        key = cache._index_key(signature, dispatcher.targetctx.codegen())
        return key in cache._cache_file._load_index()
    except Exception as exc:  # noqa: BLE001 - numba's internals moved: compile in line
        log.debug("numba cache index not read: %s", exc)
        return True


def _compile_in_child(name: str) -> None:
    """Compile the kernel ``name`` into the disk cache in a child process.

    A compilation takes about 180 MB of heap (and a minute on a loaded 2-core machine) that
    the process would keep after it; in a child, the run's process only loads the result. On
    any failure (the cache not writable, the child killed) the caller compiles in line.
    """
    import subprocess

    code = "import sys; from hgcli import compiled; getattr(compiled.Kernels(), sys.argv[1])"
    log.info("compiled engine: compiling %s into %s (once per machine)", name, cache_dir())
    env = {**os.environ, _IN_LINE: "1"}  # the child compiles itself, never in a child of its own
    try:
        subprocess.run(
            [sys.executable, "-c", code, name], check=True, timeout=1800, env=env,
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
        )  # fmt: skip
    except (OSError, subprocess.SubprocessError) as exc:
        log.debug("compiling %s in a child failed (%s): compiled here", name, exc)


def kernels() -> Kernels:
    """The compiled kernels, with the one the control law runs loaded and called once."""
    global _kernels
    with _lock:
        if _kernels is None:
            _kernels = Kernels()
            release_compiler_pages()  # what numba's import made resident, before the loading
    if _kernels.__dict__.get("_warm") is None:
        _warm_up(_kernels)
        _kernels.__dict__["_warm"] = True
        release_compiler_pages()
    return _kernels


def release_compiler_pages() -> int:
    """Give back the memory the loading of the kernels left resident; returns the bytes.

    Once the kernels are loaded, the control law runs their machine code (in memory of its
    own) and never the compiler: LLVM's code and read-only data (``libllvmlite.so``, about
    70 MB made resident by numba's import and the loading of a kernel) stay mapped but are not
    needed. Their clean pages are dropped from the process (``madvise(MADV_DONTNEED)`` on the
    library's read-only mappings that hold no private page: what is dropped is read again from
    the file if it is ever run again, e.g. for another kernel), and glibc returns its free
    heap to the system (``malloc_trim``). Linux only; elsewhere, or on any error, nothing.
    """
    if not sys.platform.startswith("linux"):
        return 0
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        libc.madvise.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int]
        before = _rss_kib()
        for start, end in _clean_readonly_mappings("libllvmlite"):
            libc.madvise(start, end - start, _MADV_DONTNEED)
        libc.malloc_trim(0)
        released = max(0, before - _rss_kib()) * 1024
    except (OSError, AttributeError, ValueError) as exc:  # no /proc, no libc: keep the pages
        log.debug("compiler pages kept: %s", exc)
        return 0
    log.debug("compiler pages released: %.0f MB", released / 1e6)
    return released


_MADV_DONTNEED = 4


def _rss_kib() -> int:
    with open("/proc/self/status", encoding="ascii") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    return 0


def _clean_readonly_mappings(library: str) -> list[tuple[int, int]]:
    """The mappings of ``library`` (a file name part) that are not writable and hold no
    private (copied-on-write) page: the ones whose pages can be dropped and read again."""
    out: list[tuple[int, int]] = []
    current: tuple[int, int] | None = None
    with open("/proc/self/smaps", encoding="utf-8", errors="replace") as f:
        for line in f:
            head = line.split(maxsplit=1)[0]
            if not head.endswith(":"):  # a mapping's first line: range perms offset dev inode path
                fields = line.split()
                start, end = (int(x, 16) for x in fields[0].split("-"))
                path = fields[5] if len(fields) > 5 else ""
                readonly = "w" not in fields[1] and fields[1].endswith("p")
                current = (start, end) if readonly and path and library in Path(path).name else None
            elif head == "Anonymous:" and current is not None:
                if int(line.split()[1]) == 0:
                    out.append(current)
                current = None
    return out


def _warm_up(k: Kernels, n: int = 7) -> None:
    """One call of the control law's kernel (``tick_kernel``, both of what it does), so that
    the first real tick finds it loaded; the other entry points load when first called."""
    eye = np.eye(4)
    J = np.zeros((6, n))
    J[:, :6] = np.eye(6)
    P = np.zeros(fused.params_size(n))
    P[fused.P_N], P[fused.P_DT] = n, 1e-3
    P[fused.P_B] = P[fused.P_BETA] = 1.0
    P[fused.P_JOINTS + n : fused.P_JOINTS + 3 * n] = 1.0
    S = np.zeros(fused.state_size(n))
    S[fused.S_RREF : fused.S_RREF + 9] = np.eye(3).ravel()
    out = np.empty(fused.unpack_sizes(n)[0])
    K = np.empty(fused.K_J + 6 * n)
    W = np.zeros(6)
    k.tick_kernel(fused.TICK_MEASURED, P, S, W, K, eye, J, eye, eye, out)
    k.tick_kernel(fused.TICK_STEP, P, S, W, K, eye, J, eye, eye, out)


class JointTorqueEstimate:
    """The `joint-torque` source's estimate compiled: ``fused.joint_torque_kernel`` run through
    ``tick_kernel``'s entry point (the machine code the control law loads: nothing more to load
    for it), with its parameters (``fused.joint_torque_params``), its scratch and its filter's
    value held here.

    Args:
        n: the robot's joints.
        sigma_cutoff: singular values of J^T at or below it are dropped.
        alpha: the first-order low-pass's step (1: not filtered).
        bias: the joints' torque offsets [N·m], subtracted first (None: zero).
    """

    def __init__(self, n: int, sigma_cutoff: float, alpha: float,
                 bias: np.ndarray | None = None) -> None:  # fmt: skip
        self._entry = kernels().entry_point("tick_kernel")
        self._P = fused.joint_torque_params(n, sigma_cutoff, alpha, bias)
        self._B, self._W = np.empty((n, 6)), np.empty((6, 6))
        #: the filtered estimate [N, N·m] (sensor frame, moment about the sensor origin),
        #: updated in place by each accepted call
        self.value = np.zeros(6)

    def __call__(self, J: np.ndarray, tau: np.ndarray, R_s: np.ndarray, p_tcp: np.ndarray,
                 p_s: np.ndarray) -> bool:  # fmt: skip
        """Filter in the estimate from the TCP Jacobian ``J`` (6 x n, base frame), the external
        torques ``tau`` and the sensor's and TCP's poses; False, and :attr:`value` unchanged,
        where a torque is not finite."""
        return self._entry(fused.TICK_JOINT_TORQUE, self._P, tau, p_tcp, p_s, R_s, J, self._B,
                           self._W, self.value)  # fmt: skip


def fused_step(params: ControlParams) -> fused.FusedStep | None:
    """A compiled :func:`controller.step` for ``params``, or None where the kernels do not
    cover them (``fused.compiles``: fewer than 6 joints); the caller then runs numpy."""
    if not fused.compiles(params):
        log.info("compiled engine: %d joints not covered, numpy step", params.ik.q_min.size)
        return None
    return TickStep(kernels())


class Unpacker:
    """``fused.unpack`` for ``n`` joints with its slices made once: the same
    :class:`StepResult`, field for field and object for object, in about half the time (the
    offsets' arithmetic and the slice objects of ``fused.unpack`` are most of its Python)."""

    def __init__(self, n: int) -> None:
        r = fused.S_FIXED + 3 * n
        self.n = n
        self.q_cmd = slice(fused.S_FIXED, fused.S_FIXED + n)
        self.q_sent = slice(fused.S_FIXED + 2 * n, r)
        self.p_ref = slice(fused.S_PREF, fused.S_PREF + 3)
        self.R_ref = slice(fused.S_RREF, fused.S_RREF + 9)
        self.twist = slice(fused.S_TWIST, fused.S_TWIST + 6)
        self.ff = slice(fused.S_FF, fused.S_FF + 6)
        self.hand_f = slice(r + fused.R_HAND, r + fused.R_HAND + 3)
        self.hand_t = slice(r + fused.R_HAND + 3, r + fused.R_HAND + 6)
        self.force = slice(r + fused.R_FORCE, r + fused.R_FORCE + 3)
        self.moment = slice(r + fused.R_MOMENT, r + fused.R_MOMENT + 3)
        self.lin = slice(r + fused.R_TWIST, r + fused.R_TWIST + 3)
        self.ang = slice(r + fused.R_TWIST + 3, r + fused.R_TWIST + 6)
        # the scalars in two short runs: the state's (S_AXIS .. S_SIGMA), the results'
        self.s_scalars = slice(fused.S_AXIS, fused.S_SIGMA + 1)
        self.r_scalars = slice(r + fused.R_SIGMA, r + fused.R_ROTATING + 1)
        assert (fused.R_SIGMA, fused.R_DAMPING, fused.R_SCALE, fused.R_ROTATING) == (18, 19, 20, 21)

    def __call__(self, out: np.ndarray, previous: Any) -> Any:
        """``fused.unpack(out, self.n, previous)``."""
        a, h, pe, pr = fused.S_AXIS, fused.S_HASFF, fused.S_PEND, fused.S_PENDROT
        x = out[self.s_scalars].tolist()
        sigma_min, damping, scale, rotating = out[self.r_scalars].tolist()
        axis = int(x[0])
        latched = _ROTATIONS[int(x[fused.S_ROT - a])]
        q_command = out[self.q_sent]
        state = _object_new(_ControlState)
        state.__dict__.update(
            q_cmd=out[self.q_cmd],
            p_ref=out[self.p_ref],
            R_ref=out[self.R_ref].reshape(3, 3),
            twist=out[self.twist],
            axis=axis,
            rotation=latched,
            ff_wrench=out[self.ff] if x[h - a] else None,
            q_rest=previous.q_rest,
            pending=(int(x[pe - a]), int(x[pe + 1 - a])),
            pending_rotation=(int(x[pr - a]), int(x[pr + 1 - a])),
            sigma=x[fused.S_SIGMA - a],
            q_sent=q_command,
        )
        return _tuple_new(_StepResult, (
            state,
            q_command,
            _tuple_new(_Wrench, (out[self.hand_f], out[self.hand_t])),
            out[self.force],
            out[self.moment],
            _tuple_new(_Twist, (out[self.lin], out[self.ang])),
            axis,
            latched if rotating else _NO_ROTATION,
            sigma_min,
            damping,
            scale,
        ))  # fmt: skip


_ROTATIONS = fused._ROTATIONS
_NO_ROTATION = fused.groups.Rotation.NONE
_ControlState, _StepResult = fused.ControlState, fused.StepResult
_Wrench, _Twist = fused.Wrench, fused.Twist
_object_new, _tuple_new = object.__new__, tuple.__new__


class TickStep(fused.FusedStep):
    """:class:`fused.FusedStep` over the compiled kernels, with the tick's Python made shorter:
    :meth:`step_measured` calls the kernel's entry point directly and builds its result with
    an :class:`Unpacker` (its slices made once per joint count). The same results, bit for
    bit and object for object, as ``FusedStep``'s (``tests/test_tick_fast.py``)."""

    def __init__(self, kernels: Kernels) -> None:
        super().__init__(kernels)
        self._entry = kernels.entry_point("tick_kernel")
        self._unpacker = Unpacker(0)

    def _finish(self, out: np.ndarray, n: int, state: Any) -> Any:
        unpacker = self._unpacker
        if unpacker.n != n:
            unpacker = self._unpacker = Unpacker(n)
        result = unpacker(out, state)
        self._state, self._S = result[0], out  # out begins with the state's layout
        return result

    def step_measured(
        self,
        state: Any,
        wrench_in_sensor: Any,
        K: np.ndarray,
        params: ControlParams,
        T_base_flange: np.ndarray,
        J_flange: np.ndarray,
        T_flange_tcp: np.ndarray,
        feedback_commanded: bool = False,
    ) -> Any:
        """``FusedStep.step_measured``: the same arguments and result."""
        cached = self._params
        if (
            state is self._state and cached is not None and cached[0] is params
            and cached[1] == feedback_commanded
        ):  # fmt: skip
            P, S, n = self._P, self._S, self._n
        else:
            P, S, n = self._packed(state, params, feedback_commanded)
        out = np.empty(fused.S_FIXED + 3 * n + fused.R_SIZE)
        W = self._W
        W[:3] = wrench_in_sensor.force  # also converts: the kernel reads float64
        W[3:] = wrench_in_sensor.torque
        self._entry(fused.TICK_STEP, P, S, W, K, T_base_flange, J_flange, T_flange_tcp,
                    T_flange_tcp, out)  # fmt: skip
        return self._finish(out, n, state)


def snapshot(
    T_base_flange: np.ndarray,
    J_flange: np.ndarray,
    q: np.ndarray,
    T_flange_tcp: np.ndarray,
    T_flange_sensor: np.ndarray,
) -> KinematicsSnapshot:
    """``Kinematics.compute``'s snapshot from the flange pose and Jacobian, compiled."""
    n = J_flange.shape[1]
    K = np.empty(fused.K_J + 6 * n)
    kernels().snapshot_kernel(T_base_flange, J_flange, T_flange_tcp, T_flange_sensor, K)
    return _snapshot_of(q, K, n)


#: The snapshot's fields in a buffer of layout ``fused.K_*``, sliced once (the offsets'
#: arithmetic was a third of the snapshot's building time).
_K_SLICES = (
    slice(fused.K_PTCP, fused.K_PTCP + 3),
    slice(fused.K_RTCP, fused.K_RTCP + 9),
    slice(fused.K_PS, fused.K_PS + 3),
    slice(fused.K_RS, fused.K_RS + 9),
    slice(fused.K_J, None),
)


def _snapshot_of(q: np.ndarray, K: np.ndarray, n: int) -> KinematicsSnapshot:
    """The :class:`KinematicsSnapshot` whose arrays are views of ``K`` (layout ``fused.K_*``),
    built without the frozen dataclass's ``__init__`` (one ``object.__setattr__`` a field:
    a microsecond a tick); the same fields, the same object."""
    p_tcp, R_tcp, p_s, R_s, J_tcp = _K_SLICES
    s = _object_new(KinematicsSnapshot)
    s.__dict__.update(
        q=q,
        p_base_tcp=K[p_tcp],
        R_base_tcp=K[R_tcp].reshape(3, 3),
        p_base_sensor=K[p_s],
        R_base_sensor=K[R_s].reshape(3, 3),
        J_base_tcp=K[J_tcp].reshape(6, n),
    )
    return s


class MeasuredKinematics:
    """``Kinematics.compute`` for the compiled engine: the same snapshot, bit for bit (numpy's
    arithmetic, ``fused.measured_kernel`` through ``fused.tick_kernel``), from
    ``Kinematics.flange`` (Pinocchio) and one kernel call instead of a dozen numpy operations.

    Args:
        kinematics: a :class:`hgcli.kinematics.Kinematics` (its ``flange`` and tool frames).

    :attr:`last` is the snapshot most recently returned and :attr:`last_packed` its arrays'
    common buffer, which ``fused.step_measured_kernel`` reads in one argument.
    """

    def __init__(self, kinematics: Any) -> None:
        self._flange = kinematics.flange
        self._T_tcp = np.array(kinematics.T_flange_tcp, dtype=float)
        self._T_sensor = np.array(kinematics.T_flange_sensor, dtype=float)
        self.n = int(kinematics.nq)
        self._size = fused.K_J + 6 * self.n
        self._kernel = kernels().entry_point("tick_kernel")
        self._scratch = np.empty(self._size)
        self._unread = np.empty(0)
        self.last: KinematicsSnapshot | None = None
        self.last_packed = self._scratch

    def __call__(self, q: np.ndarray) -> KinematicsSnapshot:
        """The snapshot at joint positions ``q`` [rad] (its arrays are new: a tick keeps it)."""
        q = np.array(q, dtype=float)
        T, J = self._flange(q)
        K = np.empty(self._size)
        u = self._unread
        self._kernel(fused.TICK_MEASURED, u, u, u, K, T, J, self._T_tcp, self._T_sensor, u)
        s = _snapshot_of(q, K, self.n)
        self.last, self.last_packed = s, K
        return s

    def tcp_position(self, q: np.ndarray) -> np.ndarray:
        """``Kinematics.compute(q).p_base_tcp``, bit for bit, in a buffer the next call
        overwrites (the watchdog's following error reads it at once)."""
        T, J = self._flange(np.asarray(q, dtype=float))
        u = self._unread
        self._kernel(fused.TICK_MEASURED, u, u, u, self._scratch, T, J, self._T_tcp,
                     self._T_sensor, u)  # fmt: skip
        return self._scratch[fused.K_PTCP : fused.K_PTCP + 3]
