"""The files `smctl can export` and `smctl export` write, by suffix, and the optional packages some of
them need (a module of its own: the commands' help names them without importing python-can, asammdf,
pyarrow or scipy)."""

#: ``smctl can export`` OUT suffix -> the format of the frames (:mod:`smctl.analysis.frame_writers`)
EXPORT_FORMATS = {
    ".log": "candump -L log, as smctl can dump writes it",
    ".asc": "Vector ASC (can.ASCWriter)",
    ".blf": "Vector BLF (can.BLFWriter)",
    ".trc": "PEAK TRC 2.1 (can.TRCWriter)",
    ".csv": "CSV, data in hex",
    ".mf4": "ASAM MDF 4 (can.MF4Writer), the DBC attached",
}

#: ``smctl export`` OUT suffix -> the format of the signals (:mod:`smctl.analysis.signal_export`)
SIGNAL_FORMATS = {
    ".csv": "CSV, one column per signal, units in the header",
    ".parquet": "Apache Parquet (pyarrow), units in the columns' metadata",
    ".mf4": "ASAM MDF 4 (asammdf), one channel group per topic, with units",
    ".mat": "MATLAB 5 .mat (scipy), one struct per topic, with units",
}

#: suffix -> (the module it needs, the extra of pyproject.toml that installs it)
NEEDS = {".mf4": ("asammdf", "mf4"), ".parquet": ("pyarrow", "parquet"), ".mat": ("scipy", "mat")}


def missing_package(suffix: str):
    """The message for a format whose optional package is not installed, or None when it is there."""
    need = NEEDS.get(suffix)
    if need is None:
        return None
    import importlib.util

    module, extra = need
    if importlib.util.find_spec(module) is not None:
        return None
    return f"expected the optional package {module} for {suffix} files: pip install 'smctl[{extra}]'"
