"""Training runs, the comparative study, ablations, robustness, the trade-off, benchmarks, the demo
and the wear-surrogate fit."""
