"""The deployment files installed with antnav (as antnav.deploy): launch profiles (*.yaml, found by name:
`antnav launch robot`), Zenoh bases (zenoh/), the robot's systemd unit (systemd/) and viewer layouts
(foxglove/). See docs/deployment.md."""
