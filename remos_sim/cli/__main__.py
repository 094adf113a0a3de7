import sys

from remos_sim.cli import main

sys.exit(main())
