"""python -m experiments.cli: the occbench command."""

import sys

from experiments.cli import main

sys.exit(main())
