"""Intrinsic-motivation rewards (plug-ins for every algorithm).

``INTRINSIC`` maps a method name to its implementation; "none" adds nothing. Curiosity (ICM),
empowerment and RND land in their own issue, behind the contract in ``base.py``.
"""

from __future__ import annotations

INTRINSIC: dict[str, object] = {"none": None}
