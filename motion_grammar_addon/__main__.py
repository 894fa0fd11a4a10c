"""``python -m motion_grammar_addon COMMAND ...`` (see docs/cli.md)."""

import sys

from .cli import main

sys.exit(main())
