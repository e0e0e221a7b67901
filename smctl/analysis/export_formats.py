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


def check_output_path(out, formats) -> str:
    """OUT's suffix (lower case), checked before a run is read: one of ``formats`` whose optional package
    is installed, a file name (not a directory) in a directory that exists; UserError otherwise. For
    `smctl can export` (:data:`EXPORT_FORMATS`) and `smctl export` (:data:`SIGNAL_FORMATS`)."""
    import pathlib

    from smctl.errors import UserError

    out = pathlib.Path(out)
    suffix = out.suffix.lower()
    if suffix not in formats:
        raise UserError(out, None, f"expected one of the suffixes {', '.join(formats)} "
                                   f"(the format of the file); got {suffix or '(no suffix)'!r}")
    missing = missing_package(suffix)
    if missing:
        raise UserError(out, None, missing)
    if out.is_dir():
        raise UserError(out, None, "expected a file name to write; this is a directory")
    parent = out.parent if str(out.parent) else pathlib.Path(".")
    if not parent.is_dir():
        raise UserError(out, None, f"expected an existing directory to write into; {parent} is not one")
    return suffix
