"""`python -m modbot` is the same as the `modbot` command."""

from modbot.cli import main

raise SystemExit(main())
