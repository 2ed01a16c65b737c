import sys

from brdfx.cli.main import main

sys.exit(main())
