"""``python -m wavetensor.cli``: the command line without the installed ``wavetensor`` script
(the core package has no ``__main__``: it never imports the command line, docs/design.md §8)."""
from wavetensor.cli import main

raise SystemExit(main())
