"""Field maps as labelled arrays: netCDF files a designer opens in one line.

    import xarray as xr
    ds = xr.open_dataset("results/demo/fields.nc")          # coordinates x, y in m
    p_sc = ds.p_sc_re + 1j * ds.p_sc_im                     # complex amplitude, Pa
    ds = studies.fields.open_fields("results/demo/fields.nc")  # the same, complex variables joined

Each complex map ``p`` (time-harmonic amplitude, ``p(x, t) = Re[p(x) exp(-i w t)]``, Pa) is
stored as ``p_re`` and ``p_im`` (netCDF has no complex type) on the dimensions ``(y, x)`` (or
``(case, y, x)``), NaN inside the cylinders where the map is of the fluid only; the layout as
data variables on the ``cylinder`` dimension (``cylinder_x``, ``cylinder_y``, ``cylinder_radius``
in m, ``cylinder_kind``, ``cylinder_sound_speed``, ``cylinder_density``: enough to solve it again;
NaN-padded when cases hold different numbers), and the source, frequency and medium as
attributes. Written with the ``h5netcdf`` engine (netCDF-4 files, readable by any netCDF tool).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

__all__ = ["field_dataset", "write_fields", "open_fields"]


def field_dataset(x, y, maps: dict, cylinders, *, world, description: str, case=None, **attrs):
    """A labelled dataset of complex maps over the grid ``x`` (nx,), ``y`` (ny,) in m.

    Args:
        maps: ``{name: (ny, nx) complex Pa}`` or, with ``case``, ``(ncase, ny, nx)``.
        cylinders: a :class:`scatter.Cylinders` or, with ``case``, one per case.
        world: the :class:`control.scenarios.World` (source position, frequency, medium).
        description: what the maps are, in words (the ``description`` attribute).
        case: labels of the cases (the leading dimension), or None for one map per name.
        attrs: further attributes (numbers or strings).
    """
    import xarray as xr

    dims = ("y", "x") if case is None else ("case", "y", "x")
    coords = dict(x=("x", np.asarray(x, float), {"units": "m"}), y=("y", np.asarray(y, float), {"units": "m"}))
    layouts = [cylinders] if case is None else list(cylinders)
    if case is not None:
        coords["case"] = ("case", [str(c) for c in case])
    n = max(len(c.radii) for c in layouts)
    pad = np.full((len(layouts), n, 5), np.nan)
    kinds = np.full((len(layouts), n), "", dtype=object)
    for i, cyl in enumerate(layouts):
        m = len(cyl.radii)
        pad[i, :m] = np.column_stack([cyl.centers, cyl.radii, cyl.sound_speed, cyl.density])
        kinds[i, :m] = [str(k) for k in cyl.kind]
    cdims = ("cylinder",) if case is None else ("case", "cylinder")
    take = (lambda a: a[0]) if case is None else (lambda a: a)
    data = {
        "cylinder_x": (cdims, take(pad[..., 0]), {"units": "m", "long_name": "cylinder centre, x"}),
        "cylinder_y": (cdims, take(pad[..., 1]), {"units": "m", "long_name": "cylinder centre, y"}),
        "cylinder_radius": (cdims, take(pad[..., 2]), {"units": "m", "long_name": "cylinder radius"}),
        "cylinder_kind": (cdims, take(kinds).astype(str), {"long_name": "penetrable, rigid or soft ('' padding)"}),
        "cylinder_sound_speed": (
            cdims,
            take(pad[..., 3]),
            {"units": "m/s", "long_name": "interior sound speed (NaN: rigid, soft, padding)"},
        ),
        "cylinder_density": (cdims, take(pad[..., 4]), {"units": "kg/m^3", "long_name": "interior density"}),
    }
    for name, values in maps.items():
        values = np.asarray(values)
        expected = (len(y), len(x)) if case is None else (len(case), len(y), len(x))
        if values.shape != expected:
            raise ValueError(f"map {name!r} has shape {values.shape}; the grid asks for {expected} (case, y, x)")
        for part, fn in (("re", np.real), ("im", np.imag)):
            data[f"{name}_{part}"] = (
                dims,
                fn(values).astype(float),
                {"units": "Pa", "long_name": f"{'real' if part == 're' else 'imaginary'} part of {name}"},
            )
    base = dict(
        description=description,
        convention="p(x, t) = Re[p(x) exp(-i omega t)]",
        frequency_Hz=float(world.frequency),
        sound_speed_m_per_s=float(world.medium.sound_speed),
        density_kg_per_m3=float(world.medium.density),
        source_x_m=float(world.source_position[0]),
        source_y_m=float(world.source_position[1]),
    )
    return xr.Dataset(data, coords=coords, attrs={k: _attribute(k, v) for k, v in dict(base, **attrs).items()})


def _attribute(name: str, value):
    """A netCDF attribute: numbers and strings as Python's, booleans as 0 / 1 (netCDF has none),
    paths as strings; anything else refused by name."""
    if isinstance(value, (bool, np.bool_)):
        return int(value)
    if isinstance(value, (int, float, np.integer, np.floating)):
        return value.item() if isinstance(value, np.generic) else value
    if isinstance(value, (str, np.str_, Path)):
        return str(value)
    raise ValueError(
        f"attribute {name!r} must be a number, a boolean or a string for netCDF; got {type(value).__name__}"
    )


def write_fields(ds, path) -> Path:
    """Write ``ds`` to the netCDF file ``path`` (atomically)."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    try:
        ds.to_netcdf(tmp, engine="h5netcdf")
    except BaseException:
        tmp.unlink(missing_ok=True)  # nothing half-written is left behind
        raise
    os.replace(tmp, path)
    return path


def open_fields(path):
    """The dataset of ``path`` with each ``name_re`` / ``name_im`` pair joined into a complex ``name``."""
    import xarray as xr

    with xr.open_dataset(path, engine="h5netcdf") as ds:
        ds = ds.load()
    for name in [v[:-3] for v in ds.data_vars if v.endswith("_re") and f"{v[:-3]}_im" in ds.data_vars]:
        if name in ds.variables:
            raise ValueError(f"{path} holds both {name!r} and its parts {name}_re / {name}_im: cannot join them")
        joined = ds[f"{name}_re"] + 1j * ds[f"{name}_im"]
        long_name = ds[f"{name}_re"].attrs.get("long_name", "").replace("real part of ", "")
        joined.attrs = {"units": ds[f"{name}_re"].attrs.get("units", "Pa"), "long_name": long_name}
        ds = ds.drop_vars([f"{name}_re", f"{name}_im"]).assign({name: joined})
    return ds
