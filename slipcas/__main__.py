import sys

from slipcas.cli import main

sys.exit(main())
