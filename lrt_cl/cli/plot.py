"""lrt-cl plot: the figures and summary of a results directory."""
from __future__ import annotations

from lrt_cl.report.plotting import plot_results


def main(a) -> None:
    for p in plot_results(a.dir):
        print(p)
