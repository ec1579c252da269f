"""Scripts that print speed and accuracy figures; run each as a module from the repository root,
e.g. `python -m benchmarks.world` (as a module, `benchmarks/pipeline.py` cannot shadow the package)."""
