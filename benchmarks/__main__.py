import sys

from eospp.bench import main

sys.exit(main())
