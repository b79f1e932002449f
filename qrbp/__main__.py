import sys

from qrbp.cli import main

sys.exit(main())
