"""``python -m turnpoint_jax.cli``: the ``turnpoint`` command."""

import sys

from turnpoint_jax.cli.entry import main

sys.exit(main())
