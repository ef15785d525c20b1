"""Print the venv's installed distributions as pins (dist-info only).

`pip freeze` also lists the egg-info metadata that the ROS wheels carry for
their inner packages (rclpy, std_msgs, ...), which are not installable from
PyPI; only real distributions (a .dist-info directory) are pinned here.
"""
import importlib.metadata as metadata

pins = {f"{d.metadata['Name']}=={d.version}" for d in metadata.distributions()
        if str(getattr(d, "_path", "")).endswith(".dist-info")
        and d.metadata["Name"].lower() != "pip"}
for pin in sorted(pins, key=str.lower):
    print(pin)
