"""`python -m eospp` is the `eospp` command."""

import sys

from eospp.cli import main

sys.exit(main())
