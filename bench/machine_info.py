#!/usr/bin/python3
"""The machine line of the bench result files, in one place for the Python benches and the shell ones
(`bench_common.hpp` writes the same line for the C++ benches).

A VM may name every CPU generation alike ("AMD EPYC"), so the family and model numbers follow the name: they tell
e.g. a Zen 4 (family 25) from a Zen 5 (family 26), whose speeds and rounding differ.

  import machine_info; machine_info.cpu()      # from bench/ (or with bench/ on sys.path)
  bench/machine_info.py                        # prints it (for shell scripts)
"""
import os


def cpu():
    """'<model name> (family F, model M), N hardware threads', from the first processor in /proc/cpuinfo."""
    info = {}
    try:
        with open("/proc/cpuinfo") as f:
            first = f.read().split("\n\n")[0]
        info = dict((k.strip(), v.strip()) for k, v in (l.split(":", 1) for l in first.splitlines() if ":" in l))
    except OSError:
        pass
    return "%s (family %s, model %s), %d hardware threads" % (
        info.get("model name", "unknown CPU"), info.get("cpu family", "?"), info.get("model", "?"), os.cpu_count())


if __name__ == "__main__":
    print(cpu())
