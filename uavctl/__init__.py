"""uavctl: a MuJoCo testbed for anti-interference multirotor flight control."""

__version__ = "0.1.0"
