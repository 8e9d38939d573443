"""Device drivers and their loopback fakes: ATI Net F/T (RDT/UDP), WAGO 750 (Modbus TCP).

Names load lazily so `import compliant.drivers` does not import pymodbus
until the WAGO reader is used.
"""

from importlib import import_module

_NAMES = {
    "NetFTDriver": ".netft",
    "FakeNetFT": ".netft_fake",
    "WagoFTReader": ".wago",
    "FakeWagoCoupler": ".wago_fake",
    "WrenchScaling": ".wago_analog",
}

__all__ = sorted(_NAMES)


def __getattr__(name):
    if name in _NAMES:
        return getattr(import_module(_NAMES[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}; available: {__all__}")
