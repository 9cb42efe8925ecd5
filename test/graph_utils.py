"""Helpers for graph tests: node processes, and an in-test rclpy node on its own context."""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor


class NodeProcess:
    """A vgsd_ros node in its own process (inherits the test's discovery range and domain)."""

    def __init__(
        self,
        module: str,
        params: dict,
        log_dir: Path,
        ros_args: list[str] = (),
        executable: str | None = None,
        env: dict | None = None,
        cwd: Path | None = None,
    ) -> None:
        """``executable``: an installed script to run instead of the checkout's module; ``env`` and
        ``cwd``: the process's environment and working directory (default: the test's)."""
        start = [executable] if executable else [sys.executable, "-m", f"vgsd_ros.nodes.{module}"]
        cmd = [*start, "--ros-args", *ros_args]
        for k, v in params.items():
            cmd += ["-p", f"{k}:={v}"]
        self.log_path = log_dir / f"{module}.log"
        self._log = open(self.log_path, "w")
        self.proc = subprocess.Popen(cmd, stdout=self._log, stderr=subprocess.STDOUT, env=env, cwd=cwd)

    def alive(self) -> bool:
        return self.proc.poll() is None

    def log(self) -> str:
        self._log.flush()
        return self.log_path.read_text()

    def stop(self, timeout: float = 10.0) -> int:
        """Ctrl-C, as a user would; returns the exit code."""
        if self.alive():
            self.proc.send_signal(signal.SIGINT)
        try:
            return self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
            raise AssertionError(f"{self.log_path.stem} did not shut down on SIGINT:\n{self.log()}")
        finally:
            self._log.close()


class GraphHarness:
    """An rclpy node in a context of its own, spun in a background thread."""

    def __init__(self, name: str = "test_graph") -> None:
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def wait_for(self, predicate, timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return
            time.sleep(0.02)
        raise AssertionError(f"timed out after {timeout} s waiting for {what}")

    def call(self, client, request, timeout: float = 10.0, resend_every: float | None = None):
        """``resend_every``: for a request that is safe to repeat (a query), send it again when no
        reply has come in that many seconds. A server that has not yet discovered the client's reply
        reader drops the reply (Fast DDS waits only briefly for the match), which a loaded machine
        makes likely on the first call to a freshly started node."""
        self.wait_for(client.service_is_ready, timeout, f"service {client.srv_name}")
        deadline = time.monotonic() + timeout
        while True:
            future = client.call_async(request)
            resend_at = deadline if resend_every is None else min(deadline, time.monotonic() + resend_every)
            while not future.done() and time.monotonic() < resend_at:
                time.sleep(0.02)
            if future.done():
                return future.result()
            client.remove_pending_request(future)
            if time.monotonic() >= deadline:
                raise AssertionError(f"timed out after {timeout} s waiting for reply from {client.srv_name}")

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)
        self.thread.join(timeout=5)
