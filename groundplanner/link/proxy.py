"""A loopback UDP proxy that drops datagrams at random, each way, from a seeded generator.

Used by the tests and the benchmark to put a lossy radio between a ground station and a vehicle:

    ground station --udpout--> 127.0.0.1:listen_port  [proxy]  --> 127.0.0.1:target_port vehicle (udpin)

Datagrams from the ground station go to the target; datagrams the target sends back to the proxy
go to the last ground-station address seen. Each direction has its own ``random.Random`` so the
drop pattern for a given message order is reproducible from ``seed``. One MAVLink UDP datagram is
one packet (pymavlink and MAVSDK both send one message per datagram), so a dropped datagram is a
lost message.
"""

from __future__ import annotations

import logging
import random
import selectors
import socket
import threading
from dataclasses import dataclass

log = logging.getLogger(__name__)


@dataclass
class ProxyStats:
    up_forwarded: int = 0     # ground station -> vehicle
    up_dropped: int = 0
    down_forwarded: int = 0   # vehicle -> ground station
    down_dropped: int = 0


class LossyUdpProxy:
    """Forward UDP between a client and ``target`` dropping a fraction ``loss`` of datagrams each way.

    ``loss`` in [0, 1); ``listen_port=0`` picks a free port (see ``.port``). Use as a context
    manager or call start()/stop(). The worker thread wakes at least every 50 ms, so stop()
    returns within ~0.1 s.
    """

    def __init__(self, target_port: int, *, loss: float = 0.0, seed: int = 0,
                 host: str = "127.0.0.1", listen_port: int = 0,
                 loss_up: float | None = None, loss_down: float | None = None):
        if not 0.0 <= loss < 1.0:
            raise ValueError(f"loss must be in [0, 1), got {loss}")
        self.host = host
        self.target = (host, int(target_port))
        self.loss_up = loss if loss_up is None else loss_up
        self.loss_down = loss if loss_down is None else loss_down
        self._rng_up = random.Random(f"{seed}-up")
        self._rng_down = random.Random(f"{seed}-down")
        self.stats = ProxyStats()
        self._front = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._front.bind((host, listen_port))
        self._back = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._back.bind((host, 0))
        self._client: tuple[str, int] | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def port(self) -> int:
        return self._front.getsockname()[1]

    @property
    def url(self) -> str:
        """pymavlink connection string for the ground-station side."""
        return f"udpout:{self.host}:{self.port}"

    def start(self) -> "LossyUdpProxy":
        self._thread = threading.Thread(target=self._run, name="lossy-udp-proxy", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self._front.close()
        self._back.close()

    def __enter__(self) -> "LossyUdpProxy":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def _run(self) -> None:
        sel = selectors.DefaultSelector()
        sel.register(self._front, selectors.EVENT_READ, "up")
        sel.register(self._back, selectors.EVENT_READ, "down")
        try:
            while not self._stop.is_set():
                for key, _ in sel.select(timeout=0.05):
                    try:
                        data, addr = key.fileobj.recvfrom(65535)
                    except OSError:
                        continue
                    if key.data == "up":
                        self._client = addr
                        if self._rng_up.random() < self.loss_up:
                            self.stats.up_dropped += 1
                            continue
                        self.stats.up_forwarded += 1
                        self._sendto(self._back, data, self.target)
                    else:
                        if self._client is None:
                            continue
                        if self._rng_down.random() < self.loss_down:
                            self.stats.down_dropped += 1
                            continue
                        self.stats.down_forwarded += 1
                        self._sendto(self._front, data, self._client)
        finally:
            sel.close()

    @staticmethod
    def _sendto(sock: socket.socket, data: bytes, addr: tuple[str, int]) -> None:
        try:
            sock.sendto(data, addr)
        except OSError as err:  # e.g. ECONNREFUSED from an ICMP port-unreachable: the peer is gone
            log.debug("proxy send to %s failed: %s", addr, err)
