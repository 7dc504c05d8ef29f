"""Judging the paper's claims from numbers (SPEC §12), one implementation for ``ftsmc compare``, the
campaign summaries, notebooks/section4.md, results/verdicts.json and RESULTS.md.

- ``rules``: the verdict words, the 1 % tie tolerance, combining verdicts, the claim record;
- ``censored``: settling times right-censored at the horizon (Kaplan-Meier, "> H");
- ``paired``: paired bootstrap comparison of two laws on the same samples;
- ``dominance``: dominance with the tolerance, Pareto fronts;
- ``fixed_time``: the fixed-time test on a scaling campaign (docs/verdicts.md);
- ``ideal_loop``: the ideal per-joint loop of SPEC §4 (exact model, perfect observer) to 1e5 rad;
- ``fits``: least-squares fits that give the same bits on any CPU (fsum), the three forms by AICc;
- ``section4``: the claims of the paper's Section IV on ``ftsmc compare`` runs;
- ``collect``: results/verdicts.json and verdicts.md from the committed results (``ftsmc verdicts``).
"""
from .rules import TIE_TOL, VERDICTS, above, best, claim, combine, smallest, table, ties  # noqa: F401
