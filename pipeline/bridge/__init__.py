"""Hardware bridge: stream checked joint targets to a robot-side driver over UDP (see docs/bridge-protocol.md).

:mod:`~pipeline.bridge.protocol` (packets), :mod:`~pipeline.bridge.preflight` (limit, torque and ZMP checks),
:mod:`~pipeline.bridge.bridge` (handshake and fixed-rate streaming), :mod:`~pipeline.bridge.watchdog`,
:mod:`~pipeline.bridge.ack_loss` (the bound on lost ACKs), :mod:`~pipeline.bridge.start_pose` (first frame
against the measured pose, move-to-start),
:mod:`~pipeline.bridge.emulator` (a MuJoCo robot speaking the protocol), :mod:`~pipeline.bridge.cli`.
"""
