"""Start-up cost of the installed package: interpreter alone, `import uwbphase`, and
`uwbphase track --help`, each run N times in a fresh process (min and median, ms).

usage: python benches/startup.py [VENV] [N]   (VENV: default the running interpreter's prefix)
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import time
from pathlib import Path


def timed_ms(cmd: list[str], n: int) -> tuple[float, float]:
    samples = []
    for _ in range(n):
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True)
        samples.append(1e3 * (time.perf_counter() - t0))
    return min(samples), statistics.median(samples)


def main() -> None:
    venv = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(sys.prefix)
    n = int(sys.argv[2]) if len(sys.argv) > 2 else 20
    python, cli = str(venv / "bin" / "python"), str(venv / "bin" / "uwbphase")
    for label, cmd in [
        ("python -c pass", [python, "-c", "pass"]),
        ("python -c 'import uwbphase'", [python, "-c", "import uwbphase"]),
        ("uwbphase track --help", [cli, "track", "--help"]),
    ]:
        lo, mid = timed_ms(cmd, n)
        print(f"{label:<30} min {lo:6.1f} ms   median {mid:6.1f} ms   ({n} runs)")


if __name__ == "__main__":
    main()
