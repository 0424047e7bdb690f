"""`python -m grammarc` is the `grammarc` command."""

import sys

from .cli import main

sys.exit(main())
