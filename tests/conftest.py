"""pytest harness: real ROS 2 (rclpy + Fast DDS) against the fts_sensing nodes (RustDDS).

Run through the one test command (`tests/run_all.sh`), or by hand:

    tests/setup_ros_venv.sh && . tests/ros_env.sh
    tests/netns_run.sh "$FTS_PYTHON" -m pytest tests

Fixtures for node tests (reuse them for every node):

- ``ros_domain``: a test-unique ROS_DOMAIN_ID (100 + ...; never 0 or 42).
- ``probe``: an rclpy node in that domain (``probe.node``), with helpers to wait for nodes,
  topics and messages and to call parameter services.
- ``ros_node``: factory ``ros_node("scanner_driver", *args, example=False, wait_for=...)``
  starting our binary in that domain; stopped with SIGINT at teardown and checked for a clean
  exit.
- ``run_node``: run a binary to completion (bad command lines, bad parameters) and get
  (returncode, stdout, stderr).

Every fixture that opens DDS refuses to run unless the process is confined to loopback
(`tests/netns_run.sh` exports FTS_NET_ISOLATION, or the network namespace holds only `lo`).
"""

from __future__ import annotations

import itertools
import os
import shlex
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable

import pytest

TESTS_DIR = Path(__file__).resolve().parent
REPO_DIR = TESTS_DIR.parent
sys.path.insert(0, str(TESTS_DIR / "golden"))
sys.path.insert(0, str(TESTS_DIR))

# ------------------------------------------------------------------ isolation


def _only_loopback() -> bool:
    try:
        out = subprocess.run(["ip", "-o", "link", "show"], capture_output=True, text=True, timeout=5).stdout
    except (OSError, subprocess.SubprocessError):
        return False
    names = [line.split(":")[1].strip().split("@")[0] for line in out.splitlines() if ":" in line]
    return names == ["lo"]


def isolation() -> str | None:
    """'netns' or 'localhost' when DDS traffic is confined to loopback, else None."""
    mode = os.environ.get("FTS_NET_ISOLATION")
    if mode == "netns":
        return mode if _only_loopback() else None
    if mode == "localhost":
        return mode
    return "netns" if _only_loopback() else None


@pytest.fixture(scope="session")
def loopback_only() -> str:
    mode = isolation()
    if mode is None:
        pytest.fail(
            "DDS tests must run confined to loopback: run them through tests/netns_run.sh "
            "(e.g. tests/netns_run.sh \"$FTS_PYTHON\" -m pytest tests) or tests/run_all.sh",
            pytrace=False,
        )
    return mode


# ------------------------------------------------------------------ domain ids

_DOMAIN_BASE = 100
_DOMAIN_SPAN = 120  # 100..219; Fast DDS allows domain ids up to 232
_domain_counter = itertools.count()


def _worker_index() -> int:
    w = os.environ.get("PYTEST_XDIST_WORKER", "gw0")
    try:
        return int(w.lstrip("gw"))
    except ValueError:
        return 0


@pytest.fixture
def ros_domain(loopback_only) -> int:
    """A ROS_DOMAIN_ID no other test of this run uses at the same time (never 0 or 42)."""
    per_worker = 30
    idx = next(_domain_counter) % per_worker
    domain = _DOMAIN_BASE + (_worker_index() * per_worker + idx) % _DOMAIN_SPAN
    assert domain not in (0, 42)
    return domain


# ------------------------------------------------------------------ binaries

_build_lock = threading.Lock()
_built: set[str] = set()


def _target_dirs() -> list[Path]:
    explicit = os.environ.get("FTS_TARGET_DIR")
    if explicit:
        return [Path(explicit)]
    base = Path(os.environ.get("CARGO_TARGET_DIR", REPO_DIR / "target"))
    profile = os.environ.get("FTS_CARGO_PROFILE")
    if profile:
        return [base / profile]
    return [base / "debug", base / "release"]


def _find(name: str, example: bool) -> Path | None:
    found = []
    for d in _target_dirs():
        p = d / "examples" / name if example else d / name
        if p.is_file() and os.access(p, os.X_OK):
            found.append(p)
    if not found:
        return None
    return max(found, key=lambda p: p.stat().st_mtime)  # the freshest build


def binary(name: str, example: bool = False, package: str | None = None) -> Path:
    """Path of our node binary (or example), building it with cargo once if it is missing."""
    p = _find(name, example)
    if p is not None:
        return p
    with _build_lock:
        key = f"{'example:' if example else ''}{name}"
        if key not in _built:
            cmd = ["cargo", "build", "--quiet"]
            # Each node crate's binary has the crate's name (issue 2).
            cmd += ["--example", name, "-p", package or "fts_node"] if example else ["-p", package or name, "--bin", name]
            if os.environ.get("FTS_CARGO_PROFILE") == "release":
                cmd.append("--release")
            if os.environ.get("FTS_NET_ISOLATION") == "netns":
                cmd.append("--offline")  # no network in the namespace: fail fast, not after retries
            print(f"conftest: {name} not built, running {shlex.join(cmd)}", file=sys.stderr)
            r = subprocess.run(cmd, cwd=REPO_DIR, capture_output=True, text=True)
            _built.add(key)
            if r.returncode != 0:
                pytest.fail(f"{shlex.join(cmd)} failed (build the binaries before the tests, e.g. "
                            f"cargo build --workspace --bins --examples):\n{r.stderr[-4000:]}", pytrace=False)
        p = _find(name, example)
        if p is None:
            pytest.fail(f"binary '{name}' not found in {[str(d) for d in _target_dirs()]} after building", pytrace=False)
        return p


def node_env(domain: int, extra: dict[str, str] | None = None) -> dict[str, str]:
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain)
    env.setdefault("RUST_BACKTRACE", "1")
    if extra:
        env.update(extra)
    return env


# ------------------------------------------------------------------ node processes


@dataclass
class NodeProcess:
    """One of our node binaries running in the test's domain."""

    name: str
    argv: list[str]
    proc: subprocess.Popen
    log_dir: Path
    stopped_rc: int | None = None

    @property
    def stdout_path(self) -> Path:
        return self.log_dir / f"{self.name}.{self.proc.pid}.stdout"

    @property
    def stderr_path(self) -> Path:
        return self.log_dir / f"{self.name}.{self.proc.pid}.stderr"

    def output(self) -> str:
        parts = []
        for p in (self.stdout_path, self.stderr_path):
            try:
                parts.append(p.read_text(errors="replace"))
            except FileNotFoundError:
                pass
        return "".join(parts)

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stop(self, sig: int = signal.SIGINT, timeout: float = 10.0) -> int:
        """Signal the node and wait for it to exit; returns the exit code."""
        if self.stopped_rc is not None:
            return self.stopped_rc
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=5)
                self.stopped_rc = -9
                raise AssertionError(f"{self.name} did not exit within {timeout} s of {signal.Signals(sig).name}:\n{self.output()[-3000:]}")
        self.stopped_rc = self.proc.returncode
        return self.stopped_rc


@pytest.fixture
def ros_node(ros_domain, tmp_path, request) -> Callable[..., NodeProcess]:
    """Factory: ros_node(binary_name, *args, example=False, package=None, env=None,
    wait_for=(name, namespace) or None, probe=None, timeout=20) -> NodeProcess.

    With ``wait_for`` and ``probe`` it returns once the node is in the ROS graph. Every node
    still running at teardown gets SIGINT and must exit with status 0.
    """
    started: list[NodeProcess] = []

    def start(
        name: str,
        *args: str,
        example: bool = False,
        package: str | None = None,
        env: dict[str, str] | None = None,
        wait_for: tuple[str, str] | None = None,
        probe: "Probe | None" = None,
        timeout: float = 20.0,
    ) -> NodeProcess:
        exe = binary(name, example=example, package=package)
        argv = [str(exe), *args]
        log_dir = tmp_path
        out = open(log_dir / "pending.stdout", "wb")
        err = open(log_dir / "pending.stderr", "wb")
        proc = subprocess.Popen(argv, stdout=out, stderr=err, env=node_env(ros_domain, env), cwd=REPO_DIR)
        out.close()
        err.close()
        os.replace(log_dir / "pending.stdout", log_dir / f"{name}.{proc.pid}.stdout")
        os.replace(log_dir / "pending.stderr", log_dir / f"{name}.{proc.pid}.stderr")
        n = NodeProcess(name=name, argv=argv, proc=proc, log_dir=log_dir)
        started.append(n)
        if wait_for is not None:
            if probe is None:
                raise ValueError("wait_for needs probe=")
            probe.wait_for_node(*wait_for, timeout=timeout, process=n)
        return n

    yield start

    problems = []
    for n in started:
        was_running = n.stopped_rc is None and n.alive()
        try:
            rc = n.stop()
        except AssertionError as e:
            problems.append(str(e))
            continue
        if was_running and rc != 0:
            problems.append(f"{n.name} exited with status {rc} after SIGINT (expected 0):\n{n.output()[-3000:]}")
        if "panicked at" in n.output():
            problems.append(f"{n.name} panicked (a node must never panic):\n{n.output()[-3000:]}")
    if problems and not (hasattr(request.node, "rep_call") and request.node.rep_call.failed):
        pytest.fail("\n".join(problems), pytrace=False)


@pytest.hookimpl(tryfirst=True, hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    rep = outcome.get_result()
    setattr(item, "rep_" + rep.when, rep)


@dataclass
class Completed:
    returncode: int
    stdout: str
    stderr: str

    def error_lines(self) -> list[str]:
        return [line for line in self.stderr.splitlines() if line.strip()]

    def assert_one_error_before_dds(self, named: str) -> None:
        """Status 2 and one error line containing `named`, printed before the node joined the
        ROS graph (as for any bad parameter value)."""
        assert self.returncode == 2, (self.returncode, self.stderr)
        lines = self.error_lines()
        assert len(lines) == 1 and named in lines[0], lines
        assert "up on ROS domain" not in self.stderr, "the node joined the graph first"


@pytest.fixture
def run_node(ros_domain) -> Callable[..., Completed]:
    """run_node(binary_name, *args, example=False, timeout=20, env=None) -> Completed.

    For command lines that must fail: the process must exit by itself within ``timeout``.
    """

    def run(name: str, *args: str, example: bool = False, package: str | None = None,
            timeout: float = 20.0, env: dict[str, str] | None = None) -> Completed:
        exe = binary(name, example=example, package=package)
        try:
            r = subprocess.run([str(exe), *args], capture_output=True, text=True,
                               env=node_env(ros_domain, env), cwd=REPO_DIR, timeout=timeout)
        except subprocess.TimeoutExpired as e:
            raise AssertionError(f"{name} {shlex.join(args)} still running after {timeout} s "
                                 f"(expected it to exit):\n{(e.stderr or b'')[-2000:]!r}") from None
        return Completed(r.returncode, r.stdout, r.stderr)

    return run


# ------------------------------------------------------------------ QoS presets


def qos_preset(name: str):
    """The suite's presets (docs/architecture.md) as rclpy QoS profiles, for subscribers that
    must match our publishers: "sensor" (best effort, keep last 5, volatile: what REP-2003 asks
    of a sensor data consumer; our sensor publishers are reliable), "state" (reliable,
    keep last 10, volatile), "latched" (reliable, transient local, depth 1)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return {
        "sensor": lambda: QoSProfile(depth=5, history=HistoryPolicy.KEEP_LAST,
                                     reliability=ReliabilityPolicy.BEST_EFFORT,
                                     durability=DurabilityPolicy.VOLATILE),
        "state": lambda: QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST,
                                    reliability=ReliabilityPolicy.RELIABLE,
                                    durability=DurabilityPolicy.VOLATILE),
        "latched": lambda: QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                                      reliability=ReliabilityPolicy.RELIABLE,
                                      durability=DurabilityPolicy.TRANSIENT_LOCAL),
    }[name]()


# ------------------------------------------------------------------ rclpy probe


class Probe:
    """An rclpy node in the test's domain with graph, topic and parameter helpers."""

    def __init__(self, domain: int, name: str = "fts_test_probe"):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.rclpy = rclpy
        self.domain = domain
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node(name, namespace="/fts_test", context=self.context,
                                      start_parameter_services=False)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def close(self) -> None:
        self.executor.remove_node(self.node)
        self.node.destroy_node()
        self.executor.shutdown()
        self.rclpy.shutdown(context=self.context)

    # -------------------------------------------------------------- spinning
    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=min(0.05, max(0.0, end - time.monotonic())))

    def spin_until(self, cond: Callable[[], Any], timeout: float, what: str = "condition") -> Any:
        end = time.monotonic() + timeout
        while True:
            v = cond()
            if v:
                return v
            if time.monotonic() >= end:
                raise AssertionError(f"timed out after {timeout} s waiting for {what}")
            self.executor.spin_once(timeout_sec=0.05)

    # -------------------------------------------------------------- graph
    def node_names(self) -> set[str]:
        """Fully qualified names of the nodes in the graph."""
        out = set()
        for name, ns in self.node.get_node_names_and_namespaces():
            out.add(("" if ns == "/" else ns) + "/" + name)
        return out

    def wait_for_node(self, name: str, namespace: str, timeout: float = 20.0,
                      process: NodeProcess | None = None) -> None:
        fq = ("" if namespace == "/" else namespace) + "/" + name

        def seen():
            if process is not None and not process.alive():
                raise AssertionError(f"{process.name} exited with {process.proc.returncode} before "
                                     f"appearing as {fq}:\n{process.output()[-3000:]}")
            return fq in self.node_names()

        try:
            self.spin_until(seen, timeout, f"node {fq} in the ROS graph")
        except AssertionError as e:
            raise AssertionError(f"{e}; nodes seen: {sorted(self.node_names())}") from None

    def topics(self) -> dict[str, list[str]]:
        return dict(self.node.get_topic_names_and_types())

    def wait_for_topic(self, topic: str, type_name: str | None = None, timeout: float = 20.0,
                       publisher: bool = True) -> None:
        def seen():
            t = self.topics().get(topic)
            if t is None or (type_name is not None and type_name not in t):
                return False
            if publisher:
                return self.node.count_publishers(topic) > 0
            return self.node.count_subscribers(topic) > 0

        try:
            self.spin_until(seen, timeout, f"topic {topic} ({type_name}) with a {'publisher' if publisher else 'subscriber'}")
        except AssertionError as e:
            raise AssertionError(f"{e}; topics seen: {self.topics()}") from None

    # -------------------------------------------------------------- messages
    def collect(self, topic: str, msg_type, n: int = 1, qos=None, timeout: float = 20.0,
                raw: bool = False) -> list:
        """Subscribe and return the first ``n`` messages (best effort keep-last 10 by default,
        which matches both reliable and best-effort publishers)."""
        from rclpy.qos import QoSProfile, ReliabilityPolicy, HistoryPolicy, DurabilityPolicy

        if qos is None:
            qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT,
                             history=HistoryPolicy.KEEP_LAST, durability=DurabilityPolicy.VOLATILE)
        got: list = []
        sub = self.node.create_subscription(msg_type, topic, got.append, qos, raw=raw)
        try:
            self.spin_until(lambda: len(got) >= n, timeout, f"{n} message(s) on {topic}")
        except AssertionError as e:
            raise AssertionError(f"{e} (got {len(got)}; publishers: {self.node.count_publishers(topic)})") from None
        finally:
            self.node.destroy_subscription(sub)
        return got[:n]

    def publisher(self, topic: str, msg_type, qos=None):
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        if qos is None:
            qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        return self.node.create_publisher(msg_type, topic, qos)

    # -------------------------------------------------------------- services
    def call(self, srv_type, service: str, request, timeout: float = 10.0):
        client = self.node.create_client(srv_type, service)
        try:
            self.spin_until(lambda: client.service_is_ready(), timeout, f"service {service}")
            fut = client.call_async(request)
            self.spin_until(lambda: fut.done(), timeout, f"response of {service}")
            if fut.exception() is not None:
                raise fut.exception()
            return fut.result()
        finally:
            self.node.destroy_client(client)

    def list_parameters(self, node_fq: str, prefixes: Iterable[str] = (), depth: int = 0) -> list[str]:
        from rcl_interfaces.srv import ListParameters

        r = self.call(ListParameters, f"{node_fq}/list_parameters",
                      ListParameters.Request(prefixes=list(prefixes), depth=depth))
        return sorted(r.result.names)

    def get_parameters(self, node_fq: str, names: list[str]) -> dict[str, Any]:
        """name -> Python value (None for PARAMETER_NOT_SET)."""
        from rcl_interfaces.srv import GetParameters

        r = self.call(GetParameters, f"{node_fq}/get_parameters", GetParameters.Request(names=names))
        assert len(r.values) == len(names), f"get_parameters returned {len(r.values)} values for {names}"
        return {n: parameter_value(v) for n, v in zip(names, r.values)}

    def set_parameters(self, node_fq: str, values: dict[str, Any]) -> dict[str, tuple[bool, str]]:
        """name -> (successful, reason)."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        params = [Parameter(k, value=v).to_parameter_msg() for k, v in values.items()]
        r = self.call(SetParameters, f"{node_fq}/set_parameters", SetParameters.Request(parameters=params))
        return {k: (res.successful, res.reason) for k, res in zip(values, r.results)}

    def describe_parameters(self, node_fq: str, names: list[str]):
        from rcl_interfaces.srv import DescribeParameters

        return self.call(DescribeParameters, f"{node_fq}/describe_parameters",
                         DescribeParameters.Request(names=names)).descriptors


def parameter_value(v) -> Any:
    """rcl_interfaces/ParameterValue -> Python value."""
    from rcl_interfaces.msg import ParameterType as T

    return {
        T.PARAMETER_NOT_SET: lambda: None,
        T.PARAMETER_BOOL: lambda: v.bool_value,
        T.PARAMETER_INTEGER: lambda: v.integer_value,
        T.PARAMETER_DOUBLE: lambda: v.double_value,
        T.PARAMETER_STRING: lambda: v.string_value,
        T.PARAMETER_BYTE_ARRAY: lambda: bytes(v.byte_array_value),
        T.PARAMETER_BOOL_ARRAY: lambda: list(v.bool_array_value),
        T.PARAMETER_INTEGER_ARRAY: lambda: list(v.integer_array_value),
        T.PARAMETER_DOUBLE_ARRAY: lambda: list(v.double_array_value),
        T.PARAMETER_STRING_ARRAY: lambda: list(v.string_array_value),
    }[v.type]()


@pytest.fixture
def probe(ros_domain) -> Probe:
    p = Probe(ros_domain)
    yield p
    p.close()
