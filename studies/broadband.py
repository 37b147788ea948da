"""Broadband scattering: a sonic crystal's band gap, and a pulse by Fourier synthesis against the FDTD.

1. **Band gap.** A finite square lattice of rigid cylinders (lattice constant ``a``) lit by a unit
   plane wave along +x; its transmission ``T(f) = mean |P|^2`` over a line of probes behind it (the
   incident intensity is 1) and its total scattering cross-section, over a band of frequencies
   (:func:`scatter.spectrum.sweep`, one truncation for all, frequencies in parallel). Bragg
   reflection from the lattice planes normal to x opens the first gap of the Gamma-X direction
   around ``f_B = c0 / (2 a)`` (half a wavelength per lattice period; Kushwaha et al., *Phys. Rev.
   Lett.* 71 (1993); Sanchez-Perez et al., *Phys. Rev. Lett.* 80 (1998) measured it on a sculpture
   of rigid cylinders in air). The page names the contiguous band around ``f_B`` where ``T`` stays
   below -10 dB.
2. **A pulse.** A Gaussian-enveloped pulse (:class:`scatter.fdtd.GaussianPulse`) from a line-source
   patch among a rigid and a penetrable cylinder: the pressure at a probe by the FDTD (without the
   single-frequency dispersion correction) against the Fourier synthesis of T-matrix solutions over
   the pulse's band (:func:`scatter.spectrum.fourier_synthesis`), with their relative L2 difference.

Writes ``transmission.csv``, ``pulse.csv``, ``pulse_summary.csv``, ``bandgap.png``, ``pulse.png``.
Each part is skipped on ``--resume`` once its CSV exists.

    python -m studies broadband --quick --out results/broadband
"""

from __future__ import annotations

import functools
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

import scatter
from control.scenarios import WORLD
from scatter.fdtd import GaussianPulse, Grid, Simulation
from scatter.spectrum import fourier_synthesis, sweep

from ._study import Study, figure, module_main, presets, save_figure
from .report import save_table

#: Transmission below this (dB) counts as inside the gap.
GAP_DB = -10.0

PRESETS = presets(
    dict(
        crystal=dict(columns=6, rows=16, lattice=0.75, radius=0.25, f_min=200.0, f_max=2000.0, frequencies=91),
        order_tol=1e-6,
        pulse=dict(ppw=30.0, half_width=3.0, duration=0.02, df=5.0),
    ),
    smoke=dict(
        crystal=dict(columns=3, rows=4, lattice=0.75, radius=0.25, f_min=300.0, f_max=1500.0, frequencies=7),
        order_tol=1e-4,
        pulse=dict(ppw=12.0, half_width=3.0, duration=0.014, df=20.0),
    ),
    full=dict(
        crystal=dict(columns=10, rows=24, lattice=0.75, radius=0.25, f_min=100.0, f_max=2200.0, frequencies=211),
        order_tol=1e-8,
        pulse=dict(ppw=40.0, half_width=3.0, duration=0.02, df=5.0),
    ),
)


def crystal(columns: int, rows: int, lattice: float, radius: float) -> scatter.Cylinders:
    """``columns`` x ``rows`` rigid cylinders of ``radius`` on a square lattice centred at the origin."""
    xs = (np.arange(columns) - (columns - 1) / 2) * lattice
    ys = (np.arange(rows) - (rows - 1) / 2) * lattice
    centers = np.array([(x, y) for x in xs for y in ys])
    return scatter.Cylinders(centers, np.full(len(centers), radius), kind="rigid")


def probes(columns: int, rows: int, lattice: float) -> np.ndarray:
    """A line of 21 probes two lattice constants behind the crystal, across its middle third."""
    x = (columns - 1) / 2 * lattice + 2 * lattice
    half = rows * lattice / 6
    return np.stack([np.full(21, x), np.linspace(-half, half, 21)], axis=1)


def _transmission_and_tscs(solution, points) -> tuple[float, float]:
    return float(np.mean(np.abs(solution.total(points)) ** 2)), float(solution.tscs())


def gap_edges(frequencies, transmission_db, centre: float, threshold: float = GAP_DB):
    """The contiguous run of frequencies around ``centre`` with transmission below ``threshold`` dB:
    ``(low, high)`` Hz, or None if the frequency nearest ``centre`` is not below it."""
    f, db = np.asarray(frequencies), np.asarray(transmission_db)
    i = int(np.argmin(np.abs(f - centre)))
    if db[i] >= threshold:
        return None
    lo = hi = i
    while lo > 0 and db[lo - 1] < threshold:
        lo -= 1
    while hi < len(f) - 1 and db[hi + 1] < threshold:
        hi += 1
    return float(f[lo]), float(f[hi])


def _bandgap(cfg, n_jobs: int) -> pd.DataFrame:
    c = cfg["crystal"]
    cyl = crystal(c["columns"], c["rows"], c["lattice"], c["radius"])
    pts = probes(c["columns"], c["rows"], c["lattice"])
    f = np.linspace(c["f_min"], c["f_max"], c["frequencies"])
    measure = functools.partial(_transmission_and_tscs, points=pts)
    rows = sweep(
        cyl, scatter.PlaneWave(0.0), f, WORLD.medium, measure, order_tol=cfg["order_tol"], n_jobs=n_jobs, progress=True
    )
    t = np.array([r[0] for r in rows])
    return pd.DataFrame(
        dict(frequency_hz=f, transmission=t, transmission_db=10 * np.log10(t), tscs_m=[r[1] for r in rows])
    )


def pulse_problem(half_width: float):
    """The pulse part's layout, source and probe (inside Omega = [-h, h]^2)."""
    cyl = scatter.Cylinders(
        [[0.0, 0.4], [0.2, -0.7]], [0.3, 0.25], kind=["rigid", "penetrable"], sound_speed=2000.0, density=1500.0
    )
    pulse = GaussianPulse((-0.6 * half_width, 0.0), 0.1, 1.0, WORLD.frequency, cycles=1.0)
    return cyl, pulse, np.array([0.5 * half_width, 0.3])


def fdtd_probe(grid, cyl, pulse, probe, duration):
    """The FDTD pressure at the cell centre nearest ``probe``: ``(times, signal, cell centre)``."""
    sim = Simulation(grid, WORLD.medium, pulse, cyl, dispersion_correction=False)
    x = grid.omega_centers
    i, j = int(np.argmin(np.abs(x - probe[0]))), int(np.argmin(np.abs(x - probe[1])))
    o = grid.n_pml
    n = grid.steps(duration)
    signal = np.empty(n)
    for s in range(n):
        sim.run(1)
        signal[s] = sim.p[o + j, o + i]
    return np.arange(1, n + 1) * grid.dt, signal, np.array([x[i], x[j]])


def synthesized_probe(cyl, pulse, point, times, df: float, n_jobs: int = 1, order_tol: float = 1e-8):
    """The pulse's pressure at ``point`` by Fourier synthesis of T-matrix solutions over its band
    (its spectrum down to ``exp(-18)`` of its peak, :meth:`GaussianPulse.band`, step ``df`` Hz): ``(signal, frequencies)``."""
    lo, hi = pulse.band(6.0)
    f = np.arange(np.floor(lo / df) * df, hi + df, df)
    f = f[f > 0]
    src = scatter.LineSource(np.array(pulse.position), 1.0)
    measure = functools.partial(_total_at, point=point)
    resp = np.array(sweep(cyl, src, f, WORLD.medium, measure, n_jobs=n_jobs, order_tol=order_tol))
    k = 2 * np.pi * f / WORLD.medium.sound_speed
    resp *= pulse.amplitude * np.exp(-0.5 * (k * pulse.sigma) ** 2)  # the Gaussian patch's line strength
    return fourier_synthesis(f, resp, pulse.spectrum(2 * np.pi * f), times), f


def _total_at(solution, point) -> complex:
    return complex(solution.total(point[None])[0])


def _pulse(cfg, n_jobs: int):
    p = cfg["pulse"]
    cyl, pulse, probe = pulse_problem(p["half_width"])
    grid = Grid.for_domain(
        p["half_width"], WORLD.frequency, WORLD.medium.sound_speed, points_per_wavelength=p["ppw"], c_max=2000.0
    )
    t, fd, cell = fdtd_probe(grid, cyl, pulse, probe, p["duration"])
    syn, f = synthesized_probe(cyl, pulse, cell, t, p["df"], n_jobs=n_jobs)
    err = float(np.linalg.norm(fd - syn) / np.linalg.norm(syn))
    ppw = (
        WORLD.medium.sound_speed / WORLD.frequency / grid.dx
    )  # in the background fluid (grid.points_per_wavelength is c_max's)
    summary = pd.DataFrame(
        [
            dict(
                quantity="probe pressure rel. L2, FDTD vs Fourier synthesis",
                value=err,
                ppw=ppw,
                top_ppw=ppw * WORLD.frequency / pulse.band(4.0)[1],
                probe_x=cell[0],
                probe_y=cell[1],
                frequencies=len(f),
                f_min=f[0],
                f_max=f[-1],
                steps=len(t),
            )
        ]
    )
    return pd.DataFrame(dict(t_s=t, fdtd=fd, synthesis=syn)), summary


def _run(run) -> pd.DataFrame:
    args, cfg, out = run.args, run.cfg, run.out
    if not (out / "transmission.csv").exists():
        table = _bandgap(cfg, args.workers)
        save_table(table, out, "transmission")
    table = pd.read_csv(out / "transmission.csv")
    if not (out / "pulse.csv").exists():
        signal, summary = _pulse(cfg, args.workers)
        save_table(summary, out, "pulse_summary")
        signal.to_csv(out / "pulse.csv", index=False)  # last: its presence marks the part done
    _figures(out, cfg)
    print(run.write_results(**cfg))
    return table


def _figures(out: Path, cfg) -> None:
    c = cfg["crystal"]
    t = pd.read_csv(out / "transmission.csv")
    fb = WORLD.medium.sound_speed / (2 * c["lattice"])
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True, constrained_layout=True)
    ax.plot(t.frequency_hz, t.transmission_db, "o-", ms=3)
    ax.axvline(fb, color="k", ls="--", lw=0.8, label=f"c0 / 2a = {fb:.0f} Hz")
    ax.axhline(GAP_DB, color="grey", ls=":", lw=0.8)
    ax.set_ylabel("transmission, dB")
    ax.set_title(f"{c['columns']} x {c['rows']} rigid cylinders, a = {c['lattice']} m, r = {c['radius']} m")
    ax.legend()
    ax2.plot(t.frequency_hz, t.tscs_m, "-")
    ax2.axvline(fb, color="k", ls="--", lw=0.8)
    ax2.set_xlabel("frequency, Hz")
    ax2.set_ylabel("TSCS, m")
    save_figure(fig, out / "bandgap.png", dpi=100)
    p = pd.read_csv(out / "pulse.csv")
    fig, ax = plt.subplots(figsize=(7, 3.5), constrained_layout=True)
    ax.plot(1e3 * p.t_s, p.synthesis, "k-", lw=2, label="T-matrix, Fourier synthesis")
    ax.plot(1e3 * p.t_s, p.fdtd, "C1--", lw=1.2, label="FDTD")
    ax.set_xlabel("time, ms")
    ax.set_ylabel("pressure at the probe, Pa")
    ax.legend()
    save_figure(fig, out / "pulse.png", dpi=100)


def render(page) -> str:
    """The results page of a broadband folder, from its CSVs and ``results.json``."""
    meta, t, s = page.meta, page.csv("transmission.csv"), page.csv("pulse_summary.csv").iloc[0]
    c = meta["crystal"]
    fb = WORLD.medium.sound_speed / (2 * c["lattice"])
    gap = gap_edges(t.frequency_hz, t.transmission_db, fb)
    at_fb = float(np.interp(fb, t.frequency_hz, t.transmission_db))
    low = t[t.frequency_hz <= 0.5 * fb]
    gap_text = (
        f"the transmission stays below {GAP_DB:g} dB from {gap[0]:.0f} to {gap[1]:.0f} Hz "
        f"({gap[0] / fb:.2f}-{gap[1] / fb:.2f} f_B) and is {at_fb:.1f} dB at f_B"
        if gap
        else f"**no gap**: the transmission at f_B is {at_fb:.1f} dB, not below {GAP_DB:g} dB"
    )
    low_text = f"; below f_B / 2 it lies between {low.transmission_db.min():.1f} and {low.transmission_db.max():.1f} dB"
    return page.markdown(
        "Broadband scattering",
        page.provenance(" Computed from `transmission.csv` and `pulse_summary.csv` by `studies.broadband.render`."),
        "## A sonic crystal's band gap",
        f"{c['columns']} x {c['rows']} rigid cylinders (radius {c['radius']} m) on a square lattice of "
        f"{c['lattice']} m, a unit plane wave along +x, {len(t)} frequencies from {t.frequency_hz.min():.0f} to "
        f"{t.frequency_hz.max():.0f} Hz (multipole accuracy {meta['order_tol']:g}); transmission = mean |P|^2 over "
        "21 probes two lattice constants behind the crystal, across its middle third. Bragg frequency "
        f"f_B = c0 / 2a = {fb:.0f} Hz: {gap_text}{low_text if len(low) else ''}.",
        figure("bandgap.png", "band gap"),
        "## A pulse: FDTD against Fourier synthesis",
        f"A Gaussian pulse (carrier {WORLD.frequency:g} Hz, envelope of one period) among a rigid and a penetrable "
        f"cylinder; the pressure at the probe ({s.probe_x:.3f}, {s.probe_y:.3f}) m over {int(s.steps)} FDTD steps "
        f"({s.ppw:.0f} points per background wavelength at the carrier, {s.top_ppw:.0f} at the band's top "
        f"(where its spectrum falls to exp(-8) of the peak), no dispersion correction) against the synthesis of "
        f"{int(s.frequencies)} T-matrix solutions from {s.f_min:.0f} to {s.f_max:.0f} Hz: relative L2 difference **{s.value:.2e}**.",
        figure("pulse.png"),
    )


FILES = ("transmission.csv", "pulse_summary.csv", "pulse.csv", "bandgap.png", "pulse.png")
STUDY = Study("broadband", __doc__, PRESETS, _run, render, FILES, workers="frequencies solved at a time")
main = STUDY.main

if __name__ == "__main__":
    module_main(__spec__)
