"""The timings README states, measured as a new user meets them: each command in a fresh process with an empty
cache of modal bases (``CVTS_MBS_CACHE``) and of compiled kernels (``NUMBA_CACHE_DIR``), one after the other.

Commands (README's quick start): ``cvts-mbs run`` (the short default job), ``cvts-mbs run refined_300kmh``
(the refined job), ``cvts-mbs frequency refined_300kmh`` (on the refined job's cache: its bases are built,
so this is the solve a user repeats), and the same frequency command on an empty cache.

    python benchmarks/readme_timings.py [--only run|refined|frequency|frequency_fresh ...] [--json PATH]

Writes benchmarks/output/readme_timings.json: per command the wall time (s), exit status, the machine (CPU
model, cores) and the load average before and after (other jobs on the machine slow every figure: quote
ranges).
"""

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: name -> (arguments of cvts-mbs, whether it starts from the caches the previous command left)
COMMANDS = {
    "run": (["run", "--quiet"], False),
    "refined": (["run", "refined_300kmh", "--quiet"], False),
    "frequency": (["frequency", "refined_300kmh", "--quiet"], True),
    "frequency_fresh": (["frequency", "refined_300kmh", "--quiet"], False),
}


def cpu_model():
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="+", choices=tuple(COMMANDS), default=list(COMMANDS))
    parser.add_argument("--json", dest="json_path", type=Path,
                        default=Path(__file__).resolve().parent / "output" / "readme_timings.json")
    args = parser.parse_args(argv)
    report = {"machine": {"cpu": cpu_model(), "cores": os.cpu_count(), "python": platform.python_version()},
              "commands": {}}
    with tempfile.TemporaryDirectory() as scratch:
        scratch = Path(scratch)
        caches = None
        for name in args.only:
            command, reuse = COMMANDS[name]
            if caches is None or not reuse:
                caches = {"CVTS_MBS_CACHE": str(Path(tempfile.mkdtemp(dir=scratch))),
                          "NUMBA_CACHE_DIR": str(Path(tempfile.mkdtemp(dir=scratch)))}
            out = scratch / name
            extra = ["--out", str(out)] if command[0] == "run" else ["--out", str(out) + ".h5"]
            load = os.getloadavg()[0]
            started = time.perf_counter()
            process = subprocess.run([sys.executable, "-m", "cvts_mbs.cli", *command, *extra], cwd=scratch,
                                     env=os.environ | caches, capture_output=True, text=True)
            wall = time.perf_counter() - started
            report["commands"][name] = {"command": "cvts-mbs " + " ".join(command), "fresh_caches": not reuse,
                                        "wall_s": wall, "returncode": process.returncode,
                                        "load_before": load, "load_after": os.getloadavg()[0],
                                        "stderr_tail": process.stderr[-400:]}
            print(f"{name:16s} {wall:7.1f} s  exit {process.returncode}  load {load:.1f}", flush=True)
    args.json_path.parent.mkdir(parents=True, exist_ok=True)
    args.json_path.write_text(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
