"""`make bench`: run every benchmark in tools/benchmarks/ and print its figures.

Each module there has ``main()`` that prints a titled block of figures (and may write PNGs
under reports/bench/). Benchmarks measure; they never fail on a figure.
"""
import importlib
import pkgutil
import sys

import tools.benchmarks as benchmarks


def main(argv=None):
    names = sorted(m.name for m in pkgutil.iter_modules(benchmarks.__path__))
    wanted = (argv if argv is not None else sys.argv[1:]) or names
    for name in names:
        if name in wanted:
            print("\n== %s ==" % name, flush=True)
            importlib.import_module("tools.benchmarks." + name).main()


if __name__ == "__main__":
    main()
