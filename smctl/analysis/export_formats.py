"""The files `smctl can export` writes, by suffix (a module of its own: the command's help names
them without importing python-can)."""

#: OUT suffix -> format written by python-can's own writer (``can.Logger``).
EXPORT_FORMATS = {
    ".log": "candump -L log (can.CanutilsLogWriter)",
    ".asc": "Vector ASC (can.ASCWriter)",
    ".blf": "Vector BLF (can.BLFWriter)",
    ".trc": "PEAK TRC 2.1 (can.TRCWriter)",
    ".csv": "python-can CSV (can.CSVWriter)",
}
