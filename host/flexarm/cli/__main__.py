"""`python -m flexarm.cli` is the `flexarm` command (the console tests start it this way)."""
import sys

from flexarm.cli import main

sys.exit(main())
