from armear_jax.cli import main

raise SystemExit(main())
