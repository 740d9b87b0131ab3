"""``python -m optcoord``: the ``optcoord`` command (:mod:`optcoord.launcher`)."""

from optcoord.launcher import main

raise SystemExit(main())
