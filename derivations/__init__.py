"""SymPy derivations of the paper's reduced equations, harmonic-balance solutions and energy rates.

Run ``python3 -m derivations.generate`` (from the repository root) to regenerate
``hmfreduced/_generated/`` and ``derivations/REPORT.md``; ``--check`` compares instead of writing.

Modules: :mod:`.symbols`, :mod:`.core` (steps, expansion, projection, comparison), :mod:`.paper`
(transcribed formulas), :mod:`.reduction` (a), :mod:`.regime1`, :mod:`.regime1a`, :mod:`.regime1b`,
:mod:`.regime2` (b), :mod:`.harmonic_balance` (the helpers 1b and 2 share), :mod:`.rates` (c),
:mod:`.second_order` (d), :mod:`.identities`, :mod:`.codegen`, :mod:`.report`, :mod:`.generate` (writes only).
"""
