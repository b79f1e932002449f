"""flight/px4sim: the simulated PX4, a MAVLink 2 autopilot around the flight model.

:class:`~flight.px4sim.vehicle.SimVehicleServer` serves :mod:`flight.sim`'s model as PX4 does
(modes, arming, failsafes, missions, parameters, telemetry); ``sim:`` URLs
(:mod:`flight.px4sim.url`) start one on a free loopback port. It is a MAVLink endpoint like any
autopilot, built on :mod:`flight.link`'s ``Link`` and transports, so it imports the link and the
link never imports it; :mod:`flight.connect` maps ``sim:`` to it.

Modules: ``vehicle`` (the server: links, clocks, streams), ``autopilot`` (arming, modes,
failsafes), ``control`` (PX4's own position and attitude loops), ``mission``, ``params``,
``telemetry`` (the messages) and ``url`` (``sim:`` options).
"""
