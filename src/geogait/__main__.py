"""``python -m geogait`` is the ``geogait`` command; Ctrl-C even during start-up exits 130."""

import sys

try:
    from geogait.cli.app import main
except KeyboardInterrupt:
    print("geogait: interrupted", file=sys.stderr)
    sys.exit(130)

sys.exit(main())
