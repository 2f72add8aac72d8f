"""`python -m antnav` is the `antnav` command."""
import sys

from antnav.cli import main

sys.exit(main())
