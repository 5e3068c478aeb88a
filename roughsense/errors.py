"""Exception types of RoughSense.

Every error the package raises on bad input is a :class:`RoughSenseError`; the CLI prints its
message and exits non-zero without a traceback. Library code never calls ``sys.exit``.
"""

from __future__ import annotations


class RoughSenseError(Exception):
    """Base class of all errors raised by RoughSense on bad input or impossible requests."""


class ConfigError(RoughSenseError, ValueError):
    """A configuration value or file is invalid (the message names the key)."""


class InputFileError(RoughSenseError, OSError):
    """An input file is missing, empty, unreadable, or not of the expected kind."""


class PointCloudError(RoughSenseError, ValueError):
    """A point cloud is empty, has no usable points, or none fall where they were asked for."""


class ImuDataError(RoughSenseError, ValueError):
    """IMU or speed data are malformed (columns, units, stamps, sample rate)."""


class FilterDesignError(RoughSenseError, ValueError):
    """A notch / band-stop filter cannot be designed with the given bands and sample rate."""


class BagError(RoughSenseError):
    """A bag cannot be read, or lacks a topic or message type the pipeline needs."""


class CostMapError(RoughSenseError, ValueError):
    """A cost map file or layer is missing or inconsistent."""


class ArgumentError(ConfigError):
    """A named choice does not exist: an unknown engine, export format, camera, layer view or
    correction model (the message lists the valid names)."""


class RenderError(RoughSenseError, RuntimeError):
    """A 3D view cannot be shown or rendered on this machine (no display, no GPU/Vulkan driver)."""


class RunError(RoughSenseError):
    """A replay stopped midway; ``.result`` holds the partial run result (whatever was processed)."""

    result: object | None = None
