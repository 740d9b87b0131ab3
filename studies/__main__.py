"""``python -m studies NAME [--out DIR] [--quick]``: one study (:data:`studies.STUDIES`), the
same as ``optcoord study NAME``."""

from studies import main

raise SystemExit(main())
