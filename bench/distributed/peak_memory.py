#!/usr/bin/env python3
"""peak_memory.py - runs a command and reports its wall time and the machine's peak memory in use.

    peak_memory.py LABEL COMMAND [ARG...]

Samples MemTotal - MemAvailable (/proc/meminfo) every 0.2 s while the command runs, so the peak
covers every process the command starts (a Dask cluster's workers included) and the page cache
it cannot give back; the figure before the start is subtracted and printed too. Prints one line
    PEAK label=LABEL seconds=S peak_gb=G baseline_gb=B exit=RC
and exits with the command's status.
"""
import subprocess
import sys
import threading
import time


def used_bytes():
    fields = {}
    with open("/proc/meminfo") as f:
        for line in f:
            name, value = line.split(":", 1)
            fields[name] = int(value.split()[0]) * 1024
    return fields["MemTotal"] - fields["MemAvailable"]


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    label, command = sys.argv[1], sys.argv[2:]
    baseline = used_bytes()
    peak = [baseline]
    done = threading.Event()

    def sample():
        while not done.is_set():
            peak[0] = max(peak[0], used_bytes())
            time.sleep(0.2)

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    t0 = time.perf_counter()
    rc = subprocess.call(command)
    seconds = time.perf_counter() - t0
    done.set()
    sampler.join()
    print(f"PEAK label={label} seconds={seconds:.1f} peak_gb={(peak[0] - baseline) / 1e9:.2f} "
          f"baseline_gb={baseline / 1e9:.2f} exit={rc}", flush=True)
    return rc


if __name__ == "__main__":
    sys.exit(main())
