"""A simulated injection-molding machine behind OPC UA: the inner controller runs on the machine, the
learning on the cell computer, as on a real one.

:class:`SimulatedMachine` is an OPC UA server (asyncua, the ``[machine]`` extra) in its own thread. Each
``StartCycle`` runs one cycle: a plant the toolbox accepts, with its own delay and noise, under the law
within a cycle, the same description :func:`~ilc_control.export_controller` generates the machine's C and
Structured Text from (run in Python here). Its address space, in the namespace ``urn:ilc-control:machine``:

==================== ============ ==========================================================
``Machine``          object
``SetpointProfile``  Double[]     writable: the indirect law's set-point profile, ``T x p``
``FeedforwardProfile`` Double[]   writable: the direct law's feed-forward input, ``T x m``
``FeedbackOn``       Int32        writable: the direct law's feedback in this cycle (0 on trial 0)
``PredictedTrace``   Double[]     the direct law's predicted state per sample, ``T x n`` (its learning
                                  reads it)
``PressureTrace``    Double[]     the last cycle's measured outputs as the controller saw them
                                  (less ``y_offset``, with the noise), ``T x p`` (sample-major)
``CommandTrace``     Double[]     the commands issued in it: ``tau`` before the cycle, then ``T``
``CycleCounter``     Int64        cycles finished; a trace belongs to the counter read with it
``CycleStatus``      Int32        the exported code's status of the last cycle (0: done)
``StartCycle()``     method       runs one cycle, returns the new counter
==================== ============ ==========================================================

After each cycle an event is fired from ``Machine`` (as EUROMAP 83's cycle-parameters event after a
finished cycle; EUROMAP 77 leaves direct control out, and no standard node holds a sampled trace, so
these names are ours: :class:`~ilc_control.deploy.opcua.OpcUaPlant` maps them to a real machine's).
"""

from __future__ import annotations

import asyncio
import socket
import threading
from typing import Any

import numpy as np

from .export import constants, python_controller
from .plants import as_plant
from .runtime import Runtime

__all__ = ["SimulatedMachine", "NAMESPACE", "NODES"]

#: the namespace of the machine's nodes
NAMESPACE = "urn:ilc-control:machine"
#: the nodes' browse names, by role (a real machine's are mapped in OpcUaPlant)
NODES = {"machine": "Machine", "setpoint": "SetpointProfile", "feedforward": "FeedforwardProfile",
         "feedback": "FeedbackOn", "predicted": "PredictedTrace", "output": "PressureTrace", "command": "CommandTrace",
         "counter": "CycleCounter", "status": "CycleStatus", "start": "StartCycle"}


def quiet_asyncua() -> None:
    """asyncua warns on every loopback connection without security ("password may get transferred in
    plaintext" with no password given, the session timeout it rounded): its loggers are set to errors
    only, unless the user has set their level already."""
    import logging

    for name in ("asyncua", "asyncua.server", "asyncua.client"):
        log = logging.getLogger(name)
        if log.level == logging.NOTSET:
            log.setLevel(logging.ERROR)


def free_address(host: str = "127.0.0.1") -> str:
    """An ``opc.tcp`` address on a port free now (the system's choice)."""
    with socket.socket() as s:
        s.bind((host, 0))
        port = s.getsockname()[1]
    return f"opc.tcp://{host}:{port}/ilc-control/machine/"


class _Controller:
    """The law within a cycle as the machine runs it: the exported code's description, in Python."""

    def __init__(self, rt: Runtime) -> None:
        self.c = constants(rt)
        self.fns, self.s = python_controller(self.c)


class SimulatedMachine:
    """An OPC UA server standing in for an injection-molding machine (see the module's table).

    Parameters
    ----------
    process : BatchProcess
        The model: trial length and, unless ``plant`` is given, the plant (with the process's delay).
    law : IndirectLaw or DirectLaw, or a design carrying one
        The law whose within-cycle part the machine's controller runs.
    plant : optional
        What the machine is: a python-control system or a ``reset()/step(u)`` object, with its own
        input delay (default: the process's plant behind its nominal delay).
    noise : float
        Standard deviation of the measurement noise on the pressure trace (seeded per cycle).
    address : str, optional
        ``opc.tcp://host:port/path``; a free port on 127.0.0.1 when None.
    contains_delay : bool
        Whether ``plant`` has the input delay itself (default); False: the machine delays the commands by
        the law's delay (a plant model without its own, as ``Experiment(contains_delay=False)``).
    x0, params, u_offset, y_offset : optional
        As for :class:`~ilc_control.Experiment`: the plant's initial state and parameters, and the
        operating point (the plant receives ``u_offset + u``; the controller sees ``y - y_offset``, the
        deviation the trace carries).
    cycle_time : float
        Seconds a cycle takes on the machine (a real one takes seconds): the traces and the counter are
        written that long after ``StartCycle`` is called, so a client waits as it would on a machine.
    u_min, u_max : optional
        The machine's actuator limits (in its controller, as the exported code applies them).

    The server starts at construction and runs in its own thread; use it as a context manager or call
    :meth:`stop`.
    """

    def __init__(self, process: Any, law: Any, plant: Any = None, *, noise: float = 0.0, address: str | None = None,
                 u_min: Any = None, u_max: Any = None, seed: int = 0, cycle_time: float = 0.0,
                 contains_delay: bool = True, x0: Any = None, params: dict | None = None, u_offset: Any = None,
                 y_offset: Any = None) -> None:
        try:
            import asyncua  # noqa: F401
        except ImportError as exc:        # pragma: no cover - the extra is installed with the tests
            raise ImportError("SimulatedMachine needs asyncua: pip install 'ilc-control[machine]'") from exc
        quiet_asyncua()
        from .._validation import as_int, as_positive_float
        from ..model.plant import add_input_delay
        from .plants import profile as offsets

        self.process = process
        self.runtime = Runtime(law, process, u_min=u_min, u_max=u_max)
        self.kind = self.runtime.kind
        self._controller = _Controller(self.runtime)
        if plant is None:
            plant, contains_delay = add_input_delay(process.plant, process.tau), True
        if not isinstance(contains_delay, bool):
            raise TypeError(f"contains_delay: expected True or False, got {contains_delay!r}")
        #: False: the machine delays the commands itself by the law's delay (a plant model without its own)
        self.contains_delay = contains_delay
        self.plant = as_plant(plant, process, x0=x0, params=params)
        # the operating point: the plant receives u_offset + u, the controller sees y - y_offset
        self.u_offset = offsets("u_offset", u_offset, process.n_inputs, process.samples)
        self.y_offset = offsets("y_offset", y_offset, process.n_outputs, process.samples)
        self.noise = as_positive_float("noise", noise, allow_zero=True)
        self.seed = as_int("seed", seed, minimum=0)
        self.cycle_time = as_positive_float("cycle_time", cycle_time, allow_zero=True)
        self.address = address or free_address()
        self.cycles = 0
        self._ready = threading.Event()
        self._error: BaseException | None = None
        self._loop = asyncio.new_event_loop()
        self._thread = threading.Thread(target=self._serve, name="simulated machine", daemon=True)
        self._thread.start()
        self._ready.wait(30)
        if self._error is not None:
            raise OSError(f"SimulatedMachine: the server did not start on {self.address} ({self._error})")
        if not self._ready.is_set():
            raise TimeoutError(f"SimulatedMachine: the server did not start on {self.address} within 30 s")

    # -- the cycle ---------------------------------------------------------------------------------------
    def run_cycle(self, profile: np.ndarray, feedback: int = 1) -> tuple[np.ndarray, np.ndarray, int]:
        """One cycle on the machine's side: the traces (``T x p`` outputs, ``tau + T`` commands) and the
        exported code's status; the direct law's predicted states are then in :attr:`predicted`
        (``T x n``). (Called by ``StartCycle``; usable without the server.)"""
        ctl, c = self._controller, self._controller.c
        T, p, m, lead = c["T"], c["P"], c["M"], c["LEAD"]
        early = np.zeros(lead * m + 1)
        y_out, u_out = np.zeros((T, p)), np.zeros((lead + T, m))
        rng = np.random.default_rng([self.seed, self.cycles])
        plant = self.plant
        y = np.asarray(plant.reset(), dtype=float).reshape(-1)
        status = ctl.fns["begin_cycle"](ctl.s, np.ascontiguousarray(profile, dtype=float).ravel(), int(feedback), early)
        if status == 0:
            u_out[:lead] = early[:lead * m].reshape(lead, m)
            line = list(u_out[:lead])           # on their way, when the machine delays them itself
            if self.contains_delay:
                for j in range(lead):           # the commands issued before the cycle, the plant at rest
                    y = np.asarray(plant.step(self.u_offset[0] + u_out[j]), dtype=float).reshape(-1)
            for t in range(T):
                measured = y - self.y_offset[t] + (self.noise * rng.standard_normal(p) if self.noise else 0.0)
                y_out[t] = measured
                u = np.zeros(m)
                status = ctl.fns["step"](ctl.s, measured, u)
                if status != 0:
                    break                       # the machine's safe state: no command more this cycle
                u_out[lead + t] = u
                line.append(u)
                sent = u if self.contains_delay else line.pop(0)
                y = np.asarray(plant.step(self.u_offset[t] + sent), dtype=float).reshape(-1)
        #: the direct law's predicted state per sample in the last cycle (what its learning reads)
        self.predicted = np.array(ctl.s.XPT[:T * c["N"]]).reshape(T, c["N"]) if c["DIRECT"] else None
        return y_out, u_out, int(status)

    # -- the server ----------------------------------------------------------------------------------------
    def _serve(self) -> None:
        asyncio.set_event_loop(self._loop)
        try:
            self._loop.run_until_complete(self._start())
        except BaseException as exc:        # reported to the constructor
            self._error = exc
            self._ready.set()
            return
        self._ready.set()
        self._loop.run_forever()

    async def _start(self) -> None:
        from asyncua import Server, ua

        server = Server()
        await server.init()
        server.set_endpoint(self.address)
        server.set_server_name("ilc-control simulated injection-molding machine")
        idx = await server.register_namespace(NAMESPACE)
        machine = await server.nodes.objects.add_object(idx, NODES["machine"])
        c = self._controller.c
        T, p, m, lead = c["T"], c["P"], c["M"], c["LEAD"]

        async def var(role: str, value: Any, vtype: Any, writable: bool = False) -> Any:
            node = await machine.add_variable(idx, NODES[role], ua.Variant(value, vtype))
            if writable:
                await node.set_writable()
            return node

        d = ua.VariantType.Double
        self._nodes = {
            "setpoint": await var("setpoint", [0.0] * (T * p), d, True),
            "feedforward": await var("feedforward", [0.0] * (T * m), d, True),
            "feedback": await var("feedback", 0, ua.VariantType.Int32, True),
            "predicted": await var("predicted", [0.0] * (T * c["N"]), d),
            "output": await var("output", [0.0] * (T * p), d),
            "command": await var("command", [0.0] * ((lead + T) * m), d),
            "counter": await var("counter", 0, ua.VariantType.Int64),
            "status": await var("status", 0, ua.VariantType.Int32)}
        events = await server.get_event_generator(emitting_node=machine.nodeid)
        lock = asyncio.Lock()

        async def start_cycle(parent: Any) -> list:
            async with lock:                # one cycle at a time, as a machine runs them
                role = "feedforward" if self.kind == "direct" else "setpoint"
                profile = np.array(await self._nodes[role].read_value(), dtype=float)
                feedback = int(await self._nodes["feedback"].read_value()) if self.kind == "direct" else 1
                y, u, status = self.run_cycle(profile, feedback)
                if self.predicted is not None:
                    await self._nodes["predicted"].write_value(ua.Variant(self.predicted.ravel().tolist(), d))
                if self.cycle_time:
                    await asyncio.sleep(self.cycle_time)        # the cycle runs on the machine meanwhile
                self.cycles += 1
                await self._nodes["output"].write_value(ua.Variant(y.ravel().tolist(), d))
                await self._nodes["command"].write_value(ua.Variant(u.ravel().tolist(), d))
                await self._nodes["status"].write_value(ua.Variant(status, ua.VariantType.Int32))
                # the counter last: a client that sees it has the traces of that cycle
                await self._nodes["counter"].write_value(ua.Variant(self.cycles, ua.VariantType.Int64))
                events.event.Message = ua.LocalizedText(f"cycle {self.cycles} finished, status {status}")
                await events.trigger()
                return [ua.Variant(self.cycles, ua.VariantType.Int64)]

        await machine.add_method(idx, NODES["start"], start_cycle, [], [ua.VariantType.Int64])
        await server.start()
        self._server = server

    def stop(self) -> None:
        """Stop the server (the thread ends with it)."""
        if not self._thread.is_alive():
            return

        async def halt() -> None:
            await self._server.stop()

        try:
            asyncio.run_coroutine_threadsafe(halt(), self._loop).result(10)
        finally:
            self._loop.call_soon_threadsafe(self._loop.stop)
            self._thread.join(10)
            if not self._thread.is_alive():
                self._loop.close()

    def __enter__(self) -> "SimulatedMachine":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.stop()

    def __repr__(self) -> str:
        return f"SimulatedMachine({self.kind} law, tau={self.process.tau}, {self.address}, {self.cycles} cycle(s))"
