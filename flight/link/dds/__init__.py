"""PX4's uXRCE-DDS bridge as ROS 2 sees it, without ROS 2: vendored ``px4_msgs`` definitions
(``msg/``), their DDS types (:mod:`.types`), topic names and versions (:mod:`.topics`), PX4's
conventions (:mod:`.conventions`), a participant confined to loopback by default (:mod:`.node`),
``dds:`` URL options (:mod:`.url`) and the link check (:mod:`.check`). The client backend is
:mod:`flight.link.dds_vehicle`."""
