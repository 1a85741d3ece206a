"""Run every benchmark of the project and print its table: python benchmarks/run_all.py

The output is also written to benchmarks/results.txt (the figures the README quotes).
"""

import contextlib
import io
import runpy
import sys
from pathlib import Path

if __name__ == "__main__":
    here = Path(__file__).parent
    log = io.StringIO()

    class Tee(io.TextIOBase):
        def write(self, s):
            sys.__stdout__.write(s)
            log.write(s)
            return len(s)

    with contextlib.redirect_stdout(Tee()):
        for script in sorted(here.glob("bench_*.py")):
            print(f"== {script.name}")
            sys.argv = [str(script)]
            runpy.run_path(str(script), run_name="__main__")
            print()
    (here / "results.txt").write_text(log.getvalue())
