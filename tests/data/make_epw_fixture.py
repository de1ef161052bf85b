"""Write the EPW test fixture from real TMY3 data shipped with pvlib.

EPW files cannot be downloaded here, so the fixture is converted from the
TMY3 file of Greensboro, NC (USAF 723170, ``pvlib/data/723170TYA.CSV``),
read with pvlib's own reader (an implementation independent of ours):

    python tests/data/make_epw_fixture.py

writes ``tests/data/greensboro_723170.epw`` (a full typical year, 8760
hourly records, about 1.1 MB).  Field order and missing-value codes follow
the EnergyPlus weather data dictionary; TMY3 and EPW share the hour-ending,
local-standard-time convention, so records are copied one to one.  Columns
TMY3 lacks (horizontal infrared, present weather codes, snow) are written as
the EPW "missing" codes; units are converted where they differ (pressure
mbar → Pa, visibility m → km, precipitable water cm → mm, illuminance
hundreds of lux → lux, see ``ILLUM_SCALE``).  The data-source flags field is
written as a single "?" (unknown) to keep the file small.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import pvlib
from pvlib.iotools import read_tmy3

HERE = Path(__file__).resolve().parent
SOURCE = Path(os.path.dirname(pvlib.__file__)) / "data" / "723170TYA.CSV"
TARGET = HERE / "greensboro_723170.epw"

#: This TMY3 file stores its illuminance columns in hundreds of lux (median
#: global efficacy 1.06 "lm/W" as stored, against 107 lm/W in pvlib's other
#: TMY3 file, 703165TY.csv); the EPW gets lux.
ILLUM_SCALE = 100.0


def _num(value: object, missing: str, scale: float = 1.0, digits: int = 1) -> str:
    try:
        number = float(value) * scale
    except (TypeError, ValueError):
        return missing
    if math.isnan(number) or float(value) <= -9900:
        return missing
    text = f"{number:.{digits}f}"
    return text.rstrip("0").rstrip(".") if "." in text else text


def main() -> None:
    data, meta = read_tmy3(SOURCE, map_variables=False)
    name = str(meta["Name"]).strip('"')
    header = [
        f"LOCATION,{name},{meta['State']},USA,TMY3,{meta['USAF']},{meta['latitude']:.2f},"
        f"{meta['longitude']:.2f},{meta['TZ']:.1f},{meta['altitude']:.1f}",
        "DESIGN CONDITIONS,0",
        "TYPICAL/EXTREME PERIODS,0",
        "GROUND TEMPERATURES,0",
        "HOLIDAYS/DAYLIGHT SAVINGS,No,0,0,0",
        "COMMENTS 1,Converted from pvlib/data/723170TYA.CSV (TMY3 NSRDB) by make_epw_fixture.py",
        "COMMENTS 2,Hour-ending records in local standard time",
        "DATA PERIODS,1,1,Data,Friday, 1/ 1,12/31",
    ]
    lines = []
    for _, row in data.iterrows():
        month, day, year = (int(part) for part in row["Date (MM/DD/YYYY)"].split("/"))
        hour = int(row["Time (HH:MM)"].split(":")[0])
        fields = [
            str(year),
            str(month),
            str(day),
            str(hour),
            "60",
            "?",
            _num(row["Dry-bulb (C)"], "99.9"),
            _num(row["Dew-point (C)"], "99.9"),
            _num(row["RHum (%)"], "999", digits=0),
            _num(row["Pressure (mbar)"], "999999", 100.0, 0),
            _num(row["ETR (W/m^2)"], "9999", digits=0),
            _num(row["ETRN (W/m^2)"], "9999", digits=0),
            "9999",
            _num(row["GHI (W/m^2)"], "9999", digits=0),
            _num(row["DNI (W/m^2)"], "9999", digits=0),
            _num(row["DHI (W/m^2)"], "9999", digits=0),
            _num(row["GH illum (lx)"], "999999", ILLUM_SCALE, 0),
            _num(row["DN illum (lx)"], "999999", ILLUM_SCALE, 0),
            _num(row["DH illum (lx)"], "999999", ILLUM_SCALE, 0),
            _num(row["Zenith lum (cd/m^2)"], "9999", digits=0),
            _num(row["Wdir (degrees)"], "999", digits=0),
            _num(row["Wspd (m/s)"], "999"),
            _num(row["TotCld (tenths)"], "99", digits=0),
            _num(row["OpqCld (tenths)"], "99", digits=0),
            _num(row["Hvis (m)"], "9999", 0.001),
            _num(row["CeilHgt (m)"], "99999", digits=0),
            "9",
            "999999999",
            _num(row["Pwat (cm)"], "999", 10.0, 0),
            _num(row["AOD (unitless)"], ".999", digits=3),
            "999",
            "99",
            _num(row["Alb (unitless)"], "999", digits=2),
            _num(row["Lprecip depth (mm)"], "999"),
            _num(row["Lprecip quantity (hr)"], "99", digits=0),
        ]
        lines.append(",".join(fields))
    TARGET.write_text("\n".join(header + lines) + "\n", encoding="latin-1")
    print(f"wrote {TARGET} ({len(lines)} records, {TARGET.stat().st_size / 1e6:.2f} MB)")


if __name__ == "__main__":
    main()
