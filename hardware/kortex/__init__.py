"""The Kinova Gen3 over Kinova's `kortex_api` (not on PyPI; see hardware/README.md), imported only when a
connection is made or injected as a `KortexApi` bundle (the tests use an in-process fake).

Modules: `errors` (this package's errors, Kortex error codes), `signals` (SIGTERM/SIGHUP while connected),
`settings` (`KortexSettings`), `session` (credentials, the API bundle, `KortexSession`), `commands` (joint
values and Base messages sent), `actions` (following our action and the measured angles), `motion`
(`KortexMotion`: checked moves) and `arm` (`KortexArm`). Import the public names from `hardware.kortex_arm`.
The checks a move must pass are the library's (`armear_jax.arm.safety`).
"""
