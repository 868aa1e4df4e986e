"""Working with ``safetrack-bridge`` over LCM: a simulated arena, hardware-in-the-loop runs, logs.

:mod:`.arena` simulates the robot and the motion capture (``safetrack arena``); :mod:`.hil`
starts the bridge, the arena and ``lcm-logger`` on an isolated loopback URL (``safetrack hil``);
:mod:`.lcmlog` reads, summarises and replays the logs; :mod:`.shared` holds what they share.
The figures of a log are in :mod:`safetrack.plotting.log`.
"""
