# Levers 0, 1, 2 pay 1.0 for <i, i+1 mod 3>, lever 3 pays 0.8 with itself; the only symmetry is
# the 3-cycle of levers 0, 1, 2 applied to both players (no transposition preserves the payoff).
# Normal-form game file (docs/experiments.md); used by docs/results.md.
kind: normal-form
name: cycle3
description: Levers 0, 1, 2 pay 1.0 for <i, i+1 mod 3>, lever 3 pays 0.8 with itself; the only symmetry
  is the 3-cycle of levers 0, 1, 2 applied to both players (no transposition preserves the payoff).
payoff:
- [0.0, 1.0, 0.0, 0.0]
- [0.0, 0.0, 1.0, 0.0]
- [1.0, 0.0, 0.0, 0.0]
- [0.0, 0.0, 0.0, 0.8]
