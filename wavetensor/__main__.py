from wavetensor.cli import main

raise SystemExit(main())
