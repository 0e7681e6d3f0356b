"""A machine over OPC UA as a cycle-level plant for :class:`~ilc_control.Experiment`.

Each trial: write the profile the learning law computed, call ``StartCycle`` (or, on a machine that
starts its cycles itself, wait for the counter to move), read the traces with the counter, and refuse
what does not belong to the cycle asked for (a counter that moved by more than one, or traces of
another length). A connection lost is tried once more after a reconnect; a machine that does not answer
within ``timeout`` is a :class:`TimeoutError`, which the experiment turns into an aborted trial (its
store keeps the completed ones, the next ``run`` repeats it).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from .machine import NAMESPACE, NODES, quiet_asyncua

__all__ = ["OpcUaPlant", "CycleRefusedError"]


class CycleRefusedError(RuntimeError):
    """What the machine answered is not the cycle asked for: said at once, not retried."""


class OpcUaPlant:
    """The machine at ``address`` (``opc.tcp://...``), driven cycle by cycle.

    Parameters
    ----------
    address : str
    nodes : dict, optional
        Browse names by role, to point at a real machine's vendor nodes (default: the simulated
        machine's, :data:`ilc_control.deploy.machine.NODES`); ``namespace`` its namespace URI.
    timeout : float
        Seconds for each request (connect, write, the cycle, read).
    start : bool
        True: this client starts each cycle (``StartCycle``); False: the machine starts them and the
        client waits for the counter to move.
    user, password, certificate, private_key : optional
        For a real machine: a user name and a client certificate, with the security policy
        Basic256Sha256 in SignAndEncrypt mode (asyncua's ``set_security_string``).
    """

    #: the experiment runs this plant a cycle at a time, not a sample at a time
    cycle_level = True

    def __init__(self, address: str, *, nodes: dict[str, str] | None = None, namespace: str = NAMESPACE,
                 timeout: float = 10.0, start: bool = True, user: str | None = None, password: str | None = None,
                 certificate: str | None = None, private_key: str | None = None) -> None:
        from .._validation import as_positive_float

        if not isinstance(address, str) or not address.startswith("opc.tcp://"):
            raise ValueError(f"address: expected an OPC UA address 'opc.tcp://host:port/...', got {address!r}")
        unknown = set(nodes or {}) - set(NODES)
        if unknown:
            raise ValueError(f"nodes: unknown role(s) {sorted(unknown)}; the roles are {sorted(NODES)}")
        self.address, self.namespace, self.start = address, namespace, bool(start)
        self.nodes = {**NODES, **(nodes or {})}
        self.timeout = as_positive_float("timeout", timeout)
        self._auth = (user, password, certificate, private_key)
        self._client: Any = None
        self._counter: int | None = None
        #: the direct law's predicted states of the last cycle read (``T x n``), None for the indirect law
        self.predicted: np.ndarray | None = None

    def fingerprint(self) -> str:
        """The machine is its address and node names (what the store checks on a resume)."""
        return f"{self.address} {sorted(self.nodes.items())}"

    # -- the connection ---------------------------------------------------------------------------------
    def _connect(self) -> None:
        from asyncua.sync import Client

        quiet_asyncua()
        client = Client(self.address, timeout=self.timeout)
        user, password, certificate, private_key = self._auth
        if user is not None:
            client.set_user(user)
            client.set_password(password or "")
        if certificate is not None:
            client.set_security_string(f"Basic256Sha256,SignAndEncrypt,{certificate},{private_key}")
        try:
            client.connect()
        except Exception as exc:
            client.tloop.stop()
            raise ConnectionError(f"OpcUaPlant: cannot connect to {self.address} ({type(exc).__name__}: {exc})") from exc
        idx = client.get_namespace_index(self.namespace)
        machine = client.nodes.objects.get_child([f"{idx}:{self.nodes['machine']}"])
        self._idx, self._machine, self._client = idx, machine, client
        self._node = {role: machine.get_child([f"{idx}:{self.nodes[role]}"])
                      for role in ("setpoint", "feedforward", "feedback", "predicted", "output", "command",
                                   "counter", "status")}

    def close(self) -> None:
        if self._client is not None:
            try:
                self._client.disconnect()
            except Exception:               # a machine already gone: nothing to close
                self._client.tloop.stop()
            self._client = None

    def _retry(self, what: str, fn: Any) -> Any:
        for attempt in (0, 1):
            try:
                if self._client is None:
                    self._connect()
                return fn()
            except CycleRefusedError:
                raise
            except Exception as exc:        # the connection, or asyncua's own errors (a bad status, a closed channel)
                self.close()
                if attempt:
                    raise ConnectionError(f"OpcUaPlant: {what} on {self.address} failed twice"
                                          f" ({type(exc).__name__}: {exc})") from exc

    # -- one cycle ----------------------------------------------------------------------------------------
    def run_cycle(self, profile: np.ndarray, feedback: int, kind: str, shapes: tuple[int, int, int, int]
                  ) -> tuple[np.ndarray, np.ndarray]:
        """Write ``profile`` (the indirect law's ``T x p`` set-point, or the direct law's ``T x m``
        feed-forward and whether its feedback runs), run one cycle, and return its traces: outputs
        ``(T, p)`` and commands ``(tau + T, m)`` (the direct law's predicted states in :attr:`predicted`)."""
        from asyncua import ua

        T, p, m, lead = shapes

        def cycle() -> tuple[np.ndarray, np.ndarray]:
            role = "feedforward" if kind == "direct" else "setpoint"
            self._node[role].write_value(ua.Variant(np.asarray(profile, dtype=float).ravel().tolist(),
                                                    ua.VariantType.Double))
            if kind == "direct":
                self._node["feedback"].write_value(ua.Variant(int(feedback), ua.VariantType.Int32))
            before = int(self._node["counter"].read_value())
            if self.start:
                self._machine.call_method(f"{self._idx}:{self.nodes['start']}")
            end = time.monotonic() + self.timeout
            while (now := int(self._node["counter"].read_value())) == before:
                if time.monotonic() > end:
                    raise CycleRefusedError(f"OpcUaPlant: no cycle finished on {self.address} within {self.timeout:g} s")
                time.sleep(0.01)
            y = np.array(self._node["output"].read_value(), dtype=float)
            u = np.array(self._node["command"].read_value(), dtype=float)
            status = int(self._node["status"].read_value())
            after = int(self._node["counter"].read_value())
            if now != before + 1 or after != now:
                raise CycleRefusedError(f"OpcUaPlant: the machine's counter went {before} -> {now} -> {after}: the traces"
                                   " read are not those of the cycle asked for (another client, or the machine's own"
                                   " cycles); not used")
            if y.size != T * p or u.size != (lead + T) * m:
                raise CycleRefusedError(f"OpcUaPlant: traces of {y.size} and {u.size} values, expected {T * p} outputs and"
                                 f" {(lead + T) * m} commands (T = {T}, tau = {lead}): the machine runs another process")
            if status != 0:
                raise CycleRefusedError(f"OpcUaPlant: the machine's controller ended cycle {now} with status {status}")
            self.predicted = (np.array(self._node["predicted"].read_value(), dtype=float).reshape(T, -1)
                              if kind == "direct" else None)
            return y.reshape(T, p), u.reshape(lead + T, m)

        return self._retry("a cycle", cycle)

    def __repr__(self) -> str:
        return f"OpcUaPlant({self.address!r})"
