"""The benchmark scripts (each ``python benchmarks/<name>.py --out DIR``), importable by name
(``from benchmarks import force_model``) so that their tests need no file paths."""
