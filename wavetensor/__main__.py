from wavetensor._cli import main

raise SystemExit(main())
