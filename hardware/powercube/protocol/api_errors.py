"""Host-side API error codes of the vendor C library (ref §5.6), for reading old logs."""

from __future__ import annotations

from typing import Final

#: Host-side API error codes of the C library, for reading old logs (ref §5.6).
API_ERRORS: Final[dict[int, str]] = {
    0: "OK",
    -201: "ERRID_DEV_FUNCTIONNOTAVAILABLE", -202: "ERRID_DEV_NOINITSTRING",
    -203: "ERRID_DEV_NODEVICENAME", -204: "ERRID_DEV_BADINITSTRING",
    -205: "ERRID_DEV_INITERROR", -206: "ERRID_DEV_NOTINITIALIZED",
    -207: "ERRID_DEV_WRITEERROR", -208: "ERRID_DEV_READERROR",
    -209: "ERRID_DEV_WRITETIMEOUT", -210: "ERRID_DEV_READTIMEOUT",
    -211: "ERRID_DEV_WRONGMESSAGEID", -212: "ERRID_DEV_WRONGCOMMANDID",
    -213: "ERRID_DEV_WRONGPARAMETERID", -214: "ERRID_DEV_EXITERROR",
    -215: "ERRID_DEV_NOMODULES", -216: "ERRID_DEV_WRONGDEVICEID",
    -217: "ERRID_DEV_NOLIBRARY", -218: "ERRID_DEV_ISINITIALIZED",
    -227: "ERRID_DEV_WRONGMODULEID", -228: "ERRID_DEV_MODULEERROR",
    -229: "ERRID_DEV_WAITTIMEOUT",
    -230: "ERRID_DEV_OPENINIFILE/CONNECTIONNOTINIT",  # D (ref §5.6)
    -231: "ERRID_DEV_PARSERERROR",
    1: "SocketCAN back-end read error/timeout (+1)",
}


def api_error_name(code: int) -> str:
    """Name of a C-API return code (ref §5.6); codes −219…−226 are EMS/MP55/FTC id errors."""
    if code in API_ERRORS:
        return API_ERRORS[code]
    if -226 <= code <= -219:
        return "ERRID_DEV_(EMS/MP55/SCHUNKFTC)_ID"
    if -310 <= code <= -300:
        return "ERRID_MOD"
    if -417 <= code <= -400:
        return "ERRID_IO"
    return f"unknown({code})"
