import sys

from rlstudy.cli import main

sys.exit(main())
