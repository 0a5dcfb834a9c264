"""What a node start costs in loading: ``Enhancer.from_file`` (backend ``auto``: conversion,
compile and self-check of every network of the file) and its warm-up, per model file, with
the ONNX cache as it is and with an empty one (the first start after an install). Each
measurement runs in a fresh process, so no import or graph is shared between them.

    python benchmarks/load_time.py MODEL [MODEL ...] [--repeats 2]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile

_CHILD = """
import json, sys, time
t0 = time.perf_counter()
from radar_diffusion_ros.runtime.enhancer import Enhancer
t1 = time.perf_counter()
enh = Enhancer.from_file(sys.argv[1])
t2 = time.perf_counter()
enh.warm_up(2)
t3 = time.perf_counter()
print(json.dumps({"import_s": t1 - t0, "load_s": t2 - t1, "warm_up_s": t3 - t2,
                  "backends": [n.backend_name for n in enh.networks]}))
"""


def measure(model: str, cache: str | None) -> dict:
    env = dict(os.environ)
    if cache is not None:
        env["RADAR_DIFFUSION_CACHE"] = cache
    out = subprocess.run(
        [sys.executable, "-c", _CHILD, model], env=env, capture_output=True, text=True, check=True
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("models", nargs="+")
    ap.add_argument("--repeats", type=int, default=2)
    args = ap.parse_args()
    rows = []
    for model in args.models:
        for _ in range(args.repeats):
            with tempfile.TemporaryDirectory(prefix="rd_cache_") as empty:
                rows.append({"model": model, "cache": "empty", **measure(model, empty)})
            measure(model, None)  # fills the user's cache if it lacks this file
            rows.append({"model": model, "cache": "warm", **measure(model, None)})
    print(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
