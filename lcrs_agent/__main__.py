import sys

from lcrs_agent.cli import main

sys.exit(main())
