"""A watchdog for tests/python: a test that runs past its limit fails the run at once, with the
Python stacks of this process and of every Python process under it (Dask's nannies and
workers), and the native stacks where gdb can attach, instead of sitting silent until ctest's
timeout kills it with nothing said.

The limit is QBVH16_TEST_LIMIT_S seconds a test (default 240; the slowest test takes about 10 s
on the 2-core machine under load). The child processes dump their stacks because
tests/CMakeLists.txt runs pytest with PYTHONFAULTHANDLER=1, which every spawned Python process
inherits: on SIGABRT each writes its threads' stacks to its stderr before dying. pytest runs
with --capture=sys, so those dumps, written to the file descriptor, reach ctest's log.
"""

import faulthandler
import os
import shutil
import signal
import subprocess
import sys
import threading

import pytest

LIMIT_S = float(os.environ.get("QBVH16_TEST_LIMIT_S", "240"))
_reporting = threading.Lock()  # one report: a timer that fires while another reports does nothing


def _children():
    """The processes under this one, with their command lines (psutil: Dask's own dependency)."""
    import psutil

    found = []
    for p in psutil.Process().children(recursive=True):
        try:
            found.append((p.pid, " ".join(p.cmdline())))
        except psutil.Error:
            pass  # gone meanwhile
    return found


def _report_and_exit(name: str) -> None:
    if not _reporting.acquire(blocking=False):
        return
    err = sys.__stderr__
    print(f"\nconftest: {name} ran past {LIMIT_S:.0f} s; stacks follow, then the run stops", file=err, flush=True)
    faulthandler.dump_traceback(file=err, all_threads=True)
    children = _children()
    gdb = shutil.which("gdb")
    for pid, command in children:
        print(f"\nconftest: process {pid}: {command}", file=err, flush=True)
        if gdb:
            # Native stacks: a process busy in the compiler shows where (ptrace may be refused).
            try:
                out = subprocess.run([gdb, "-batch", "-p", str(pid), "-ex", "thread apply all bt 12"],
                                     capture_output=True, text=True, timeout=60).stdout
                print("\n".join(l for l in out.splitlines() if l.startswith(("#", "Thread"))), file=err, flush=True)
            except (OSError, subprocess.SubprocessError) as e:
                print(f"conftest: gdb: {e}", file=err, flush=True)
    for pid, _ in children:
        try:
            os.kill(pid, signal.SIGABRT)  # its faulthandler writes its Python stacks
        except OSError:
            pass
    threading.Event().wait(5)  # time for them to write
    os._exit(3)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    """Each test's whole protocol: its setup (module fixtures such as a LocalCluster included),
    its call and its teardown (where those fixtures close)."""
    timer = threading.Timer(LIMIT_S, _report_and_exit, args=(item.nodeid,))
    timer.daemon = True
    timer.start()
    try:
        yield
    finally:
        timer.cancel()
