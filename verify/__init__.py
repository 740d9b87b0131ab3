"""verify: independent checkers of the conditions optcoord's designs rely on.

Each checker recomputes its condition from plain numbers and returns a :class:`Verdict`.  A
checker never imports the optcoord module whose output it checks.
"""

from verify.verdict import Verdict

__all__ = ["Verdict"]
