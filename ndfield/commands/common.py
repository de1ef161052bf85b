"""Argument parsing shared by several subcommands."""

from __future__ import annotations


def parse_panorama_size(text: str) -> tuple[int, int]:
    """``"128x64"`` -> (128, 64), checking the 2:1 equirectangular shape.

    Raises
    ------
    ndfield.cli.CliError
        For text that is not ``WIDTHxHEIGHT`` or not 2:1.
    """
    from ndfield.cli import CliError

    try:
        width_text, height_text = text.lower().split("x")
        width, height = int(width_text), int(height_text)
    except ValueError:
        raise CliError(f"--size {text!r}: expected WIDTHxHEIGHT, e.g. 128x64") from None
    if height < 2 or width != 2 * height:
        raise CliError(f"--size {text!r}: a panorama needs width = 2 x height")
    return width, height


def hour_irradiance(
    args, site, time, hint: str = "give --dni and --dhi"
) -> tuple[float, float, str]:  # noqa: ANN001
    """DNI and DHI [W/m²] for ``time``: ``--dni``/``--dhi`` or the site's weather record.

    Returns ``(dni, dhi, source)`` where ``source`` says where the values came from.
    """
    import numpy as np

    from ndfield.cli import CliError
    from ndfield.model.inputs.site import SiteError
    from ndfield.model.inputs.weather import WeatherFormatError

    if (args.dni is None) != (args.dhi is None):
        raise CliError("give both --dni and --dhi, or neither (to use the weather file)")
    source = "command line"
    if args.dni is None:
        try:
            weather = site.weather()
            index = weather.record_index(time)
        except (SiteError, WeatherFormatError, ValueError, OSError) as error:
            raise CliError(str(error)) from None
        dni, dhi = float(weather.dni_wm2[index]), float(weather.dhi_wm2[index])
        if not (np.isfinite(dni) and np.isfinite(dhi)):
            raise CliError(
                f"{weather.meta.path}: record {weather.times[index].isoformat()} has missing "
                f"DNI or DHI; {hint}"
            )
        source = f"{weather.meta.path.name} record {weather.times[index].isoformat()}"
    else:
        dni, dhi = args.dni, args.dhi
    if not (dni >= 0 and dhi >= 0):
        raise CliError(f"DNI and DHI must be >= 0 W/m2, got {dni} and {dhi}")
    return dni, dhi, source
