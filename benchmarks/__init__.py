"""Benchmarks: `python -m benchmarks [--size quick|full] [--out FILE.json]` (= `eospp bench`)."""
