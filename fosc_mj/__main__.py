import sys

from fosc_mj.cli import main

sys.exit(main())
