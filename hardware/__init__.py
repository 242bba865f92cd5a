"""The real-arm edge: `kortex_arm` (Kinova Gen3 over kortex_api), `recorder` (16SoundsUSB capture),
`vision_streams` (the vision module's RTSP colour and depth), `calibration` (chirp gain/delay) and the
`armear deploy | record | calibrate` subcommands in `cli`. It imports `armear_jax`, never the reverse.
Nothing here has been tried on real hardware yet (see README.md).
"""
