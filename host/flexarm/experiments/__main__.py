"""`python -m flexarm.experiments [NAME ...] [--json]`: the papers' experiments (flexarm.experiments.papers)."""
import sys

from flexarm.experiments.papers import main

sys.exit(main())
