"""Generated closed forms of the three regimes; written by ``python3 -m derivations.generate``.

Do not edit: regenerate instead (``--check`` verifies the checked-in files).
"""

from . import regime1a, regime1b, regime2

__all__ = ["regime1a", "regime1b", "regime2"]
