"""What users run: benchmarks, scoring, sweeps, reports and recordings."""
