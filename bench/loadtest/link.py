"""A link emulator for the load test: TCP forwarders on 127.0.0.1 that add a one-way delay and a
bandwidth cap to each direction of each link, the two things tc netem would impose.

Every byte read from one side is released to the other side no earlier than `delay` after it
arrived, and, with a cap, no faster than `bytes_per_s`: a chunk's release is
max(arrival + delay, end of the previous chunk's release) and it occupies the link for
len / bytes_per_s. Reading and writing are separate tasks, so chunks in flight overlap as on a
real link (a 10 ms link carries many chunks at once) instead of queueing behind each other's
delay. TCP's own flow control still applies end to end: the forwarder holds at most
`max_buffered` bytes per direction before it stops reading, as a bounded router queue would.
"""

from __future__ import annotations

import asyncio
import collections
import os
import platform
import socket
import subprocess
import threading
import time


def probe_netem() -> str:
    """'yes' if this kernel accepts a netem qdisc (tried in a throwaway network namespace),
    otherwise the reason; the load test then emulates links in user space."""
    name = f"tilecast-netem-probe-{os.getpid()}"
    try:
        subprocess.run(["ip", "netns", "add", name], check=True, capture_output=True, timeout=10)
    except (OSError, subprocess.SubprocessError) as e:
        return f"no: cannot create a network namespace ({e})"
    try:
        result = subprocess.run(["ip", "netns", "exec", name, "tc", "qdisc", "add", "dev", "lo",
                                 "root", "netem", "delay", "1ms"], capture_output=True, text=True,
                                timeout=10)
        if result.returncode == 0:
            return "yes"
        return "no: tc qdisc add ... netem: " + (result.stderr.strip() or "failed")
    except (OSError, subprocess.SubprocessError) as e:
        return f"no: {e}"
    finally:
        subprocess.run(["ip", "netns", "del", name], capture_output=True, timeout=10)


def machine_description() -> str:
    model = ""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return f"{model}, {os.cpu_count()} CPUs, Linux {platform.release()}"


class LinkEmulator:
    def __init__(self, target: tuple[str, int], delay_s: float, bytes_per_s: float,
                 max_buffered: int = 4 << 20):
        self.target = target
        self.delay_s = delay_s
        self.bytes_per_s = bytes_per_s
        self.max_buffered = max_buffered
        self._forwarded = 0
        self._lock = threading.Lock()
        self._loop = asyncio.new_event_loop()
        self._servers = []
        self._thread = threading.Thread(target=self._loop.run_forever, daemon=True)
        self._thread.start()

    def add_link(self) -> int:
        """A new listening port on 127.0.0.1; each connection to it is one emulated link to the
        target."""
        future = asyncio.run_coroutine_threadsafe(self._listen(), self._loop)
        return future.result(timeout=10)

    def bytes_forwarded(self) -> int:
        with self._lock:
            return self._forwarded

    def close(self) -> None:
        async def stop():
            for server in self._servers:
                server.close()
            tasks = [t for t in asyncio.all_tasks() if t is not asyncio.current_task()]
            for task in tasks:
                task.cancel()
            # Let the cancelled connections run their cleanup before the loop stops, or they
            # are destroyed pending and print tracebacks at exit.
            await asyncio.gather(*tasks, return_exceptions=True)
        try:
            asyncio.run_coroutine_threadsafe(stop(), self._loop).result(timeout=10)
        except Exception:  # noqa: BLE001 (closing: nothing left to report to)
            pass
        self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join(timeout=10)
        if not self._thread.is_alive():
            self._loop.close()

    async def _listen(self) -> int:
        server = await asyncio.start_server(self._connection, "127.0.0.1", 0)
        self._servers.append(server)
        return server.sockets[0].getsockname()[1]

    async def _connection(self, client_reader, client_writer):
        try:
            server_reader, server_writer = await asyncio.open_connection(*self.target)
        except OSError:
            client_writer.close()
            return
        try:
            for writer in (client_writer, server_writer):
                writer.get_extra_info("socket").setsockopt(socket.IPPROTO_TCP,
                                                           socket.TCP_NODELAY, 1)
            await asyncio.gather(self._direction(client_reader, server_writer),
                                 self._direction(server_reader, client_writer),
                                 return_exceptions=True)
        finally:
            # Also when close() cancels this task: the far ends see the link go down.
            for writer in (client_writer, server_writer):
                writer.close()

    async def _direction(self, reader, writer):
        queue: collections.deque = collections.deque()
        buffered = 0
        wake = asyncio.Event()
        room = asyncio.Event()
        room.set()
        link_free_at = 0.0
        closed = False

        async def read_side():
            nonlocal buffered, link_free_at, closed
            loop = asyncio.get_running_loop()
            while True:
                await room.wait()
                data = await reader.read(256 << 10)
                if not data:
                    closed = True
                    wake.set()
                    return
                now = loop.time()
                release = now + self.delay_s
                if self.bytes_per_s > 0:
                    release = max(release, link_free_at) + len(data) / self.bytes_per_s
                    link_free_at = release
                queue.append((release, data))
                buffered += len(data)
                if buffered >= self.max_buffered:
                    room.clear()
                wake.set()

        async def write_side():
            nonlocal buffered
            loop = asyncio.get_running_loop()
            while True:
                while not queue:
                    if closed:
                        if writer.can_write_eof():
                            writer.write_eof()
                        return
                    wake.clear()
                    await wake.wait()
                release, data = queue[0]
                wait = release - loop.time()
                if wait > 0:
                    await asyncio.sleep(wait)
                queue.popleft()
                # Counted before the write: once written, the far end may act on these bytes
                # (a coordinator may complete the job they finish) before this task runs again
                # after drain(), and a reader of bytes_forwarded() then must already see them.
                with self._lock:
                    self._forwarded += len(data)
                writer.write(data)
                await writer.drain()
                buffered -= len(data)
                if buffered < self.max_buffered:
                    room.set()

        await asyncio.gather(read_side(), write_side())


if __name__ == "__main__":
    # Self-check: the round trip through a 10 ms link takes >= 20 ms, and 1 MB at 80 Mbit/s
    # (10 MB/s) takes >= 0.1 s each way (the two directions overlap).
    import socketserver

    class Echo(socketserver.BaseRequestHandler):
        def handle(self):
            self.request.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            while True:
                data = self.request.recv(1 << 16)
                if not data:
                    return
                self.request.sendall(data)

    class Server(socketserver.ThreadingTCPServer):
        daemon_threads = True  # A handler still in recv() must not hold up the exit.

    server = Server(("127.0.0.1", 0), Echo)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    links = LinkEmulator(server.server_address, 0.010, 10e6)
    port = links.add_link()
    with socket.create_connection(("127.0.0.1", port)) as s:
        s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        t0 = time.monotonic()
        s.sendall(b"x")
        s.recv(1)
        rtt = time.monotonic() - t0
        payload = b"y" * 1_000_000
        t0 = time.monotonic()
        s.sendall(payload)
        got = 0
        while got < len(payload):
            got += len(s.recv(1 << 20))
        transfer = time.monotonic() - t0
    links.close()
    server.shutdown()
    server.server_close()
    print(f"rtt {rtt * 1e3:.1f} ms, 1 MB echoed in {transfer:.3f} s")
    assert rtt >= 0.020, rtt
    assert transfer >= 0.1, transfer
