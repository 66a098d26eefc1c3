"""Cross-play trials: the runner, process supervision, server probing, stress."""
