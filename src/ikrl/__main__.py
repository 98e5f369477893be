import sys

from ikrl.cli import main

sys.exit(main())
